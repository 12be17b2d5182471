// fb_media against ffprobe/ffmpeg as the reference: round trips with measured
// error bounds, exact frame counts and rates, audio sync, and one-line errors.
#include <catch2/catch.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <malloc.h>
#include <random>
#include <thread>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "tests/media/media_test_util.h"

using namespace facebooth;
using namespace media_test;

namespace {

// Writes n synthetic frames; returns what finish() returned.
int64_t write_clip(const std::string& path, int n, int w, int h, VideoWriterOptions opt = {}) {
  VideoWriter wr(path, w, h, opt);
  for (int i = 0; i < n; ++i) wr.write(synthetic_frame(i, w, h));
  return wr.finish();
}

// The message of the Error `f` throws, or "" if it throws none.
template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

void check_one_line_error(const std::string& msg, const std::string& path, const std::string& problem) {
  INFO("error: " << msg);
  CHECK(msg.rfind(path + ": ", 0) == 0);
  CHECK(msg.find(problem) != std::string::npos);
  CHECK(msg.find('\n') == std::string::npos);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

TEST_CASE("round trip: count, rate, size exact, pixels within 3 levels at crf 18, yuv420p High") {
  TempDir dir;
  const std::string out = dir.file("round.mp4");
  const int n = 90, w = 640, h = 480;
  VideoWriterOptions opt;
  opt.fps = 30;
  opt.crf = 18;
  std::vector<cv::Mat> frames;
  for (int i = 0; i < n; ++i) frames.push_back(synthetic_frame(i, w, h));
  auto t0 = std::chrono::steady_clock::now();
  {
    VideoWriter wr(out, w, h, opt);
    for (const cv::Mat& fr : frames) wr.write(fr);
    REQUIRE(wr.finish() == n);
  }
  const double write_s = seconds_since(t0);

  // The encode as ffprobe sees it: what players will see.
  CHECK(ffprobe_entry(out, "v:0", "stream=codec_name") == "h264");
  CHECK(ffprobe_entry(out, "v:0", "stream=pix_fmt") == "yuv420p");
  const std::string profile = ffprobe_entry(out, "v:0", "stream=profile");
  CHECK(profile.find("4:4:4") == std::string::npos);
  CHECK(profile == "High");
  CHECK(ffprobe_entry(out, "v:0", "stream=r_frame_rate") == "30/1");
  CHECK(ffprobe_entry(out, "v:0", "stream=avg_frame_rate") == "30/1");
  CHECK(ffprobe_frame_count(out) == n);
  CHECK(ffprobe_entry(out, "v:0", "stream=nb_frames") == std::to_string(n));

  const VideoInfo info = probe(out);
  CHECK(info.container == "mp4");
  CHECK(info.codec == "h264");
  CHECK(info.width == w);
  CHECK(info.height == h);
  CHECK(info.fps == Approx(30.0));
  CHECK(info.frame_count == n);
  CHECK(info.duration_s == Approx(3.0).margin(1e-3));
  CHECK_FALSE(info.audio);

  t0 = std::chrono::steady_clock::now();
  {
    VideoReader timing(out);
    Frame f;
    while (timing.read(f)) {
    }
  }
  const double read_s = seconds_since(t0);

  VideoReader rd(out);
  CHECK(rd.info().frame_count == n);
  Frame f;
  int got = 0;
  double sum_err = 0, worst = 0;
  while (rd.read(f)) {
    REQUIRE(f.image.type() == CV_8UC3);
    REQUIRE(f.image.size() == cv::Size(w, h));
    CHECK(f.index == got);
    // Frame i is presented at i/30 s (±1 ms: the stamps are rational).
    CHECK(std::llabs(f.pts_us - static_cast<int64_t>(std::llround(got * 1e6 / 30))) <= 1000);
    cv::Mat diff;
    cv::absdiff(f.image, frames[static_cast<size_t>(got)], diff);
    const cv::Scalar m = cv::mean(diff);
    const double e = (m[0] + m[1] + m[2]) / 3;
    sum_err += e;
    worst = std::max(worst, e);
    ++got;
  }
  CHECK(got == n);
  const double mean_err = sum_err / std::max(got, 1);
  std::printf("[measured] round trip 640x480 x%d crf 18: mean abs error %.3f levels (worst frame %.3f); "
              "encode %.1f fps, decode %.1f fps\n",
              n, mean_err, worst, n / write_s, n / read_s);
  CHECK(mean_err < 3.0);
  CHECK(worst < 4.0);
}

TEST_CASE("crf 0 is lossless: High 4:4:4 Predictive, 4:2:0, only the colour conversion's error left") {
  // x264 refuses lossless in High profile ("high profile doesn't support
  // lossless"), so crf 0, accepted everywhere, failed at the first frame.
  TempDir dir;
  const int n = 12, w = 320, h = 240;
  std::vector<cv::Mat> frames;
  for (int i = 0; i < n; ++i) frames.push_back(synthetic_frame(i, w, h));
  auto mean_error = [&](int crf) {
    const std::string out = dir.file("crf" + std::to_string(crf) + ".mp4");
    VideoWriterOptions opt;
    opt.fps = 30;
    opt.crf = crf;
    {
      VideoWriter wr(out, w, h, opt);
      for (const cv::Mat& fr : frames) wr.write(fr);
      REQUIRE(wr.finish() == n);
    }
    CHECK(ffprobe_entry(out, "v:0", "stream=pix_fmt") == "yuv420p");
    CHECK(ffprobe_entry(out, "v:0", "stream=profile") == (crf == 0 ? "High 4:4:4 Predictive" : "High"));
    VideoReader rd(out);
    Frame f;
    int got = 0;
    double sum = 0;
    while (rd.read(f)) {
      cv::Mat diff;
      cv::absdiff(f.image, frames[static_cast<size_t>(got++)], diff);
      const cv::Scalar m = cv::mean(diff);
      sum += (m[0] + m[1] + m[2]) / 3;
    }
    CHECK(got == n);
    return sum / std::max(got, 1);
  };
  const double lossless = mean_error(0), crf18 = mean_error(18);
  std::printf("[measured] 320x240 x%d: mean abs error crf 0 %.3f, crf 18 %.3f levels\n", n, lossless, crf18);
  // Measured 1.35 against 1.73: nearly all of the error is the BGR <-> 4:2:0
  // conversion's, which crf 0 keeps; the encoder adds none of its own.
  CHECK(lossless < crf18 - 0.2);
}

TEST_CASE("fractional and PAL rates are exact: 30000/1001 and 25") {
  TempDir dir;
  for (const auto& [fps, expect] : {std::pair{30000.0 / 1001.0, std::string("30000/1001")}, {25.0, std::string("25/1")}}) {
    const std::string out = dir.file("rate.mp4");
    VideoWriterOptions opt;
    opt.fps = fps;
    REQUIRE(write_clip(out, 40, 320, 240, opt) == 40);
    CHECK(ffprobe_entry(out, "v:0", "stream=r_frame_rate") == expect);
    CHECK(ffprobe_frame_count(out) == 40);
    const VideoInfo info = probe(out);
    CHECK(info.fps == Approx(fps).epsilon(1e-6));
    CHECK(info.frame_count == 40);
    CHECK(info.duration_s == Approx(40 / fps).margin(1e-3));
  }
}

TEST_CASE("audio: AAC from a WAV, cut at the offset, as long as the video, and in sync") {
  TempDir dir;
  // 4 s of silence with a 440 Hz tone from exactly 1.5 s: where the tone
  // lands in the output measures the offset and the sync to the sample.
  const std::string wav = dir.file("tone.wav");
  REQUIRE(ffmpeg("-f lavfi -i \"aevalsrc=if(gte(t\\,1.5)\\,0.5*sin(2*PI*440*t)\\,0):s=48000:d=4\" -ac 2 " +
                 quote(wav)));
  const std::string out = dir.file("with_audio.mp4");
  VideoWriterOptions opt;
  opt.fps = 30;
  opt.audio_from = wav;
  opt.audio_offset_s = 0.5;
  const int n = 60;  // 2.0 s
  REQUIRE(write_clip(out, n, 320, 240, opt) == n);

  CHECK(ffprobe_entry(out, "a:0", "stream=codec_name") == "aac");
  CHECK(ffprobe_frame_count(out) == n);
  const double vdur = std::stod(ffprobe_entry(out, "v:0", "stream=duration"));
  const double adur = std::stod(ffprobe_entry(out, "a:0", "stream=duration"));
  const double astart = std::stod(ffprobe_entry(out, "a:0", "stream=start_time"));
  const double vstart = std::stod(ffprobe_entry(out, "v:0", "stream=start_time"));
  CHECK(vdur == Approx(2.0).margin(1e-3));
  CHECK(std::abs(adur - vdur) < 1.0 / 30);
  CHECK(std::abs(astart - vstart) < 1.0 / 30);

  const VideoInfo info = probe(out);
  REQUIRE(info.audio);
  CHECK(info.audio->codec == "aac");
  CHECK(info.audio->sample_rate == 48000);
  CHECK(info.audio->channels == 2);
  CHECK(std::abs(info.audio->duration_s - info.duration_s) < 1.0 / 30);

  // Decode the output's audio the way a player does (ffmpeg honours the
  // priming edit) and find the tone's onset: 1.5 s - 0.5 s offset = 1.0 s.
  const RunResult pcm = run("ffmpeg -nostdin -loglevel error -i " + quote(out) + " -vn -ac 1 -ar 48000 -f s16le -");
  REQUIRE(pcm.status == 0);
  const auto* s = reinterpret_cast<const int16_t*>(pcm.out.data());
  const size_t count = pcm.out.size() / 2;
  size_t onset = count;
  for (size_t k = 0; k < count; ++k)
    if (std::abs(s[k]) > 3000) {
      onset = k;
      break;
    }
  REQUIRE(onset < count);
  const double onset_s = static_cast<double>(onset) / 48000;
  std::printf("[measured] audio: video %.4f s, audio %.4f s (start %.4f), tone onset %.4f s (expected 1.0000)\n",
              vdur, adur, astart, onset_s);
  CHECK(onset_s == Approx(1.0).margin(0.005));
}

TEST_CASE("audio from a video file's own track (MP4 with H.264 + AAC)") {
  TempDir dir;
  const std::string src = dir.file("src.mp4");
  REQUIRE(ffmpeg("-f lavfi -i testsrc=size=160x120:rate=25 -f lavfi -i sine=f=300:sample_rate=44100 -t 3 "
                 "-c:v libx264 -pix_fmt yuv420p -c:a aac -shortest " +
                 quote(src)));
  const std::string out = dir.file("out.mp4");
  VideoWriterOptions opt;
  opt.fps = 25;
  opt.audio_from = src;
  opt.audio_offset_s = 1.0;
  REQUIRE(write_clip(out, 25, 160, 120, opt) == 25);
  const VideoInfo info = probe(out);
  REQUIRE(info.audio);
  CHECK(info.audio->sample_rate == 44100);
  CHECK(std::abs(info.audio->duration_s - 1.0) < 1.0 / 25);
}

TEST_CASE("audio asked for from a file without audio: one-line error naming that file") {
  TempDir dir;
  const std::string silent = dir.file("silent.mp4");
  REQUIRE(write_clip(silent, 10, 160, 120) == 10);
  VideoWriterOptions opt;
  opt.audio_from = silent;
  const std::string out = dir.file("out.mp4");
  check_one_line_error(error_of([&] { VideoWriter w(out, 160, 120, opt); }), silent, "no audio stream");
  opt.audio_from = dir.file("nowhere.wav");
  check_one_line_error(error_of([&] { VideoWriter w(out, 160, 120, opt); }), opt.audio_from, "file does not exist");
  CHECK_FALSE(fs::exists(out));
}

TEST_CASE("bad inputs: each a one-line Error naming the file, from probe() and VideoReader") {
  TempDir dir;
  const std::string missing = dir.file("missing.mp4");
  const std::string empty = dir.file("empty.mp4");
  std::ofstream(empty).close();
  const std::string text = dir.file("notes.txt");
  std::ofstream(text) << "This is not a video.\nJust some words.\n";
  const std::string wav = dir.file("sound.wav");
  REQUIRE(ffmpeg("-f lavfi -i sine=d=1 " + quote(wav)));
  const std::string jpg = dir.file("still.jpg");
  REQUIRE(cv::imwrite(jpg, synthetic_frame(0, 64, 48)));

  // Ours writes moov at the end: cut in half, the moov is gone.
  const std::string whole = dir.file("whole.mp4");
  REQUIRE(write_clip(whole, 30, 320, 240) == 30);
  const std::string cut = dir.file("cut.mp4");
  fs::copy_file(whole, cut);
  fs::resize_file(cut, fs::file_size(whole) / 2);
  // Cut just before its moov: a recording that was never finished.
  const std::string nomoov = dir.file("nomoov.mp4");
  {
    std::ifstream in(whole, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t moov = bytes.rfind("moov");
    REQUIRE(moov != std::string::npos);
    std::ofstream(nomoov, std::ios::binary) << bytes.substr(0, moov - 4);
  }
  // ffmpeg's faststart puts moov first: cut, the mdat runs past the end.
  const std::string fast = dir.file("fast.mp4");
  REQUIRE(ffmpeg("-f lavfi -i testsrc=size=320x240:rate=25 -t 2 -c:v libx264 -pix_fmt yuv420p -movflags +faststart " +
                 quote(fast)));
  const std::string fastcut = dir.file("fastcut.mp4");
  fs::copy_file(fast, fastcut);
  fs::resize_file(fastcut, fs::file_size(fast) * 2 / 3);

  const std::vector<std::pair<std::string, std::string>> cases = {
      {missing, "file does not exist"},
      {empty, "empty file"},
      {text, "not a video file (no video stream)"},
      {wav, "not a video file (no video stream)"},
      {jpg, "not a video file (a still image)"},
      {cut, "truncated or corrupt (mdat box needs"},
      {nomoov, "truncated or corrupt (no moov box: the recording was not finished)"},
      {fastcut, "truncated or corrupt (mdat box needs"},
      {dir.path().string(), "is a directory"},
  };
  for (const auto& [path, problem] : cases) {
    check_one_line_error(error_of([&] { probe(path); }), path, problem);
    check_one_line_error(error_of([&] { VideoReader r(path); }), path, problem);
  }
}

TEST_CASE("writer destroyed without finish(): nothing at the output, no temporaries, old file kept") {
  TempDir dir;
  const std::string out = dir.file("never.mp4");
  {
    VideoWriter w(out, 320, 240, {});
    for (int i = 0; i < 20; ++i) w.write(synthetic_frame(i, 320, 240));
  }  // as if the job threw
  CHECK_FALSE(fs::exists(out));
  CHECK(fs::is_empty(dir.path()));

  // Same with audio asked for (two temporaries), over an existing good file.
  const std::string wav = dir.file("a.wav");
  REQUIRE(ffmpeg("-f lavfi -i sine=d=2 " + quote(wav)));
  std::ofstream(out) << "previous good output";
  {
    VideoWriterOptions opt;
    opt.audio_from = wav;
    VideoWriter w(out, 320, 240, opt);
    for (int i = 0; i < 5; ++i) w.write(synthetic_frame(i, 320, 240));
  }
  std::ifstream in(out);
  std::string first_word;
  in >> first_word;
  CHECK(first_word == "previous");
  CHECK(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()) == 2);  // out + wav
}

TEST_CASE("writer refuses odd sizes, wrong frames, zero frames, with the output named") {
  TempDir dir;
  const std::string out = dir.file("o.mp4");
  check_one_line_error(error_of([&] { VideoWriter w(out, 641, 480, {}); }), out, "is odd");
  check_one_line_error(error_of([&] { VideoWriter w(out, 640, 481, {}); }), out, "is odd");
  {
    VideoWriter w(out, 320, 240, {});
    check_one_line_error(error_of([&] { w.write(cv::Mat(240, 322, CV_8UC3)); }), out, "322x240");
    check_one_line_error(error_of([&] { w.write(cv::Mat(240, 320, CV_8UC1)); }), out, "not 8-bit BGR");
  }
  {
    VideoWriter w(out, 320, 240, {});
    check_one_line_error(error_of([&] { w.finish(); }), out, "no frames");
  }
  CHECK(fs::is_empty(dir.path()));
}

TEST_CASE("MPEG-1 (.mpg) and MJPEG (.avi) inputs: probe counts as ffprobe does, reader decodes all") {
  TempDir dir;
  struct Case {
    std::string file, args, codec, container;
  };
  const std::vector<Case> cases = {
      {dir.file("clip.mpg"), "-c:v mpeg1video -q:v 4", "mpeg1video", "mpeg"},
      {dir.file("clip.avi"), "-c:v mjpeg -q:v 4", "mjpeg", "avi"},
  };
  for (const Case& c : cases) {
    REQUIRE(ffmpeg("-f lavfi -i testsrc=size=352x288:rate=25 -t 3 " + c.args + " " + quote(c.file)));
    const long long ref = ffprobe_frame_count(c.file);
    REQUIRE(ref == 75);
    const VideoInfo info = probe(c.file);
    CHECK(info.codec == c.codec);
    CHECK(info.container == c.container);
    CHECK(info.width == 352);
    CHECK(info.height == 288);
    CHECK(info.fps == Approx(25));
    CHECK(info.frame_count == ref);
    VideoReader rd(c.file);
    Frame f;
    int64_t got = 0, last_pts = -1;
    while (rd.read(f)) {
      CHECK(f.image.size() == cv::Size(352, 288));
      CHECK(f.pts_us > last_pts);
      last_pts = f.pts_us;
      ++got;
    }
    CHECK(got == ref);
    CHECK(last_pts == Approx(74 * 40000).margin(1000));
  }
}

TEST_CASE("a frame handed out stays intact after the next read") {
  TempDir dir;
  const std::string out = dir.file("k.mp4");
  REQUIRE(write_clip(out, 10, 320, 240) == 10);
  VideoReader rd(out);
  Frame a, b;
  REQUIRE(rd.read(a));
  const cv::Mat copy = a.image.clone();
  REQUIRE(rd.read(b));
  CHECK(cv::norm(a.image, copy, cv::NORM_INF) == 0);
  CHECK(a.image.data != b.image.data);
}

// Two encodes of the same n frames, decoded: how many frames are equal, and
// the largest difference in levels.
struct DecodedAgreement {
  int same = 0;
  double worst = 0;
};
DecodedAgreement decoded_agreement(const std::string& first, const std::string& second, int n) {
  VideoReader a(first), b(second);
  Frame fa, fb;
  DecodedAgreement r;
  for (int i = 0; i < n; ++i) {
    REQUIRE(a.read(fa));
    REQUIRE(b.read(fb));
    const double d = cv::norm(fa.image, fb.image, cv::NORM_INF);
    r.worst = std::max(r.worst, d);
    r.same += d == 0;
  }
  return r;
}

TEST_CASE("quality mode has no rate cap, and the same frames encode the same whatever the timing") {
  // Noise does not compress: at crf 18 it needs far more than x264enc's
  // default cap in quality mode (2048 kbit/s with a 600 ms buffer), which
  // made capped 720p encodes depend on the encoder threads' timing.
  constexpr int n = 12, w = 1280, h = 720;
  std::vector<cv::Mat> frames;
  cv::RNG rng(13);
  for (int i = 0; i < n; ++i) {
    cv::Mat f(h, w, CV_8UC3);
    rng.fill(f, cv::RNG::UNIFORM, 0, 256);
    frames.push_back(f);
  }
  TempDir dir;
  auto encode = [&](const std::string& path, bool jitter) {
    VideoWriter wr(path, w, h, {});
    std::mt19937 pause(7);
    for (const cv::Mat& f : frames) {
      wr.write(f);
      if (jitter) std::this_thread::sleep_for(std::chrono::milliseconds(pause() % 40));
    }
    return wr.finish();
  };
  const std::string steady = dir.file("steady.mp4"), jittered = dir.file("jittered.mp4");
  REQUIRE(encode(steady, false) == n);
  REQUIRE(encode(jittered, true) == n);
  const double seconds = n / 30.0;
  const double capped_bytes = (2048e3 / 8) * (seconds + 0.6);  // what the cap and its buffer let through
  const double bytes = static_cast<double>(std::filesystem::file_size(steady));
  INFO("steady encode " << bytes << " bytes; a 2048 kbit/s cap allows about " << capped_bytes);
  CHECK(bytes > 4 * capped_bytes);
  const DecodedAgreement agree = decoded_agreement(steady, jittered, n);
  INFO("largest difference " << agree.worst << " levels");
  CHECK(agree.same == n);
}

TEST_CASE("the same frames encode the same whatever the heap held before (x264's AVX-512 code at 360x288)") {
  // Debian 12's libx264 with AVX-512 reads memory it never wrote at some
  // sizes (video_writer.cpp), so grid's 360x288 encode followed whatever the
  // heap held. Here the heap's leftovers are made to differ with glibc's
  // M_PERTURB (allocations filled with a pattern). Without AVX-512 the encode
  // never depended on them; a sanitizer's allocator ignores M_PERTURB
  // (mallopt returns 0) and the two encodes are compared as their heaps come.
  constexpr int n = 50, w = 360, h = 288;
  cv::Mat texture(h + n * 3, w + n * 2, CV_8UC3);
  cv::RNG rng(29);
  rng.fill(texture, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 2.5);
  std::vector<cv::Mat> frames;
  for (int i = 0; i < n; ++i) frames.push_back(texture(cv::Rect(2 * i, 3 * i, w, h)).clone());
  TempDir dir;
  bool heaps_differ = true;
  auto encode = [&](const std::string& path, int perturb) {
    heaps_differ = heaps_differ && mallopt(M_PERTURB, perturb) == 1;
    VideoWriter wr(path, w, h, {});
    for (const cv::Mat& f : frames) wr.write(f);
    const int written = wr.finish();
    mallopt(M_PERTURB, 0);
    return written;
  };
  const std::string plain = dir.file("plain.mp4"), perturbed = dir.file("perturbed.mp4");
  REQUIRE(encode(plain, 0) == n);
  REQUIRE(encode(perturbed, 165) == n);
  if (!heaps_differ) WARN("this allocator ignores M_PERTURB: the two heaps were not made to differ");
  const DecodedAgreement agree = decoded_agreement(plain, perturbed, n);
  INFO("largest difference " << agree.worst << " levels");
  CHECK(agree.same == n);
}
