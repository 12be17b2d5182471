// Time is the clips' own: a variable-frame-rate target, a
// 25 fps source into a 30 fps target, and a variable-rate source. The result
// has the target's duration and frame times, its sound the target's length,
// and a flash (a white frame) in the target is still at its time in the
// result. ffmpeg makes the variable-rate clips (every 4th frame dropped,
// timestamps kept, as a phone's clip has them); ffprobe measures.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"
#include "tests/fixtures/fixture_test_util.h"
#include "tests/media/media_test_util.h"

using namespace facebooth;
namespace fs = std::filesystem;
using media_test::ffmpeg;
using media_test::ffprobe_entry;
using media_test::quote;

namespace {

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}

// A talking-face clip at `fps` with a 440 Hz tone as its sound; frame `flash`
// (if >= 0) white. Through ffmpeg when `drop_every_4th`: a variable rate.
std::string clip(const media_test::TempDir& d, const std::string& name, double fps, int frames, uint64_t seed,
                 int flash, bool drop_every_4th) {
  facebooth::fixtures::FixtureSpec s;
  s.photo = fbtest::require_photo(seed % 2 ? "astronaut.png" : "messi5.jpg");
  s.frames = frames;
  s.fps = fps;
  s.seed = seed;
  s.rotation_deg = 4;
  auto q = facebooth::fixtures::generate(s, fbtest::detector());
  if (flash >= 0) q.images[static_cast<size_t>(flash)].setTo(cv::Scalar(255, 255, 255));
  const std::string tone = d.file(name + ".wav"), cfr = d.file(name + (drop_every_4th ? ".cfr.mp4" : ".mp4"));
  REQUIRE(ffmpeg("-f lavfi -i sine=f=440:d=" + std::to_string(frames / fps + 0.5) + " " + quote(tone)));
  VideoWriterOptions o;
  o.fps = fps;
  o.crf = 12;
  o.audio_from = tone;
  VideoWriter w(cfr, s.width, s.height, o);
  for (const cv::Mat& im : q.images) w.write(im);
  w.finish();
  if (!drop_every_4th) return cfr;
  const std::string vfr = d.file(name + ".mp4");
  REQUIRE(ffmpeg("-i " + quote(cfr) + " -vf \"select='mod(n\\,4)'\" -fps_mode passthrough -c:v libx264 -crf 12 -c:a copy " +
                 quote(vfr)));
  return vfr;
}

struct Timing {
  std::vector<int64_t> pts_us;
  std::vector<double> brightness;
  double duration_s = 0, audio_s = 0;
};
Timing measure(const std::string& f) {
  Timing t;
  VideoReader r(f);
  Frame fr;
  while (r.read(fr)) {
    t.pts_us.push_back(fr.pts_us);
    t.brightness.push_back(cv::mean(fr.image)[0]);
  }
  t.duration_s = std::stod(ffprobe_entry(f, "v:0", "stream=duration"));
  const std::string a = ffprobe_entry(f, "a:0", "stream=duration");
  t.audio_s = a.empty() ? 0 : std::stod(a);
  return t;
}
size_t brightest(const Timing& t) {
  return static_cast<size_t>(std::max_element(t.brightness.begin(), t.brightness.end()) - t.brightness.begin());
}

// The result against its target: same frames at the same times (to a
// millisecond), duration within one frame, sound within 50 ms, the flash in place.
void check_against_target(const std::string& result, const std::string& target_file, const char* what) {
  const Timing r = measure(result), t = measure(target_file);
  const VideoInfo ti = probe(target_file), ri = probe(result);
  REQUIRE(r.pts_us.size() == t.pts_us.size());
  int64_t worst = 0;
  for (size_t k = 0; k < r.pts_us.size(); ++k) worst = std::max(worst, std::abs(r.pts_us[k] - t.pts_us[k]));
  const size_t fr = brightest(r), ft = brightest(t);
  std::printf("%s: target %zu frames %.4f s (%s, %.3f fps), result %.4f s (%s, %.3f fps), worst frame-time error "
              "%.3f ms, audio %.4f s vs target %.4f s, flash at %.4f s vs %.4f s\n",
              what, t.pts_us.size(), t.duration_s, ti.variable_frame_rate ? "variable" : "constant", ti.fps,
              r.duration_s, ri.variable_frame_rate ? "variable" : "constant", ri.fps, worst * 1e-3, r.audio_s,
              t.audio_s, r.pts_us[fr] * 1e-6, t.pts_us[ft] * 1e-6);
  CHECK(ri.variable_frame_rate == ti.variable_frame_rate);
  CHECK(worst <= 1000);
  CHECK(std::abs(r.duration_s - t.duration_s) <= 1.0 / ti.fps);
  CHECK(std::abs(r.audio_s - t.duration_s) <= 0.05);
  CHECK(fr == ft);
  CHECK(std::abs(r.pts_us[fr] - t.pts_us[ft]) <= 1000);
  CHECK(r.brightness[fr] > 200);
}

ReplayResult run(const std::string& source, const std::string& target, const std::string& out, RetimeDirection dir) {
  TrackedClip s = load_source(source, model(), fbtest::detector(), nullptr, true);
  TrackedClip t = load_target(target, model(), fbtest::detector(), true);
  ReplayOptions o;
  o.quiet = true;
  o.retime = dir;
  o.method = BlendMethod::MaskSeam;  // the timing is the same for every method; this one is quick
  return replay(s, t, out, o, model());
}

}  // namespace

TEST_CASE("a variable-frame-rate target keeps its duration, frame times, sound and flash") {
  media_test::TempDir d;
  // 48 frames at 30 fps, every 4th dropped: 36 frames over 1.6 s (average
  // 22.5 fps, the container saying 30/1); the flash on kept frame 17 (n = 22).
  const std::string target = clip(d, "target", 30, 48, 41, 22, true);
  const std::string source = clip(d, "source", 30, 40, 42, -1, false);
  const VideoInfo ti = probe(target);
  REQUIRE(ti.variable_frame_rate);
  REQUIRE(ti.frame_count == 36);
  CHECK(ti.fps == Approx(36 / ti.duration_s).epsilon(1e-6));
  const ReplayResult r = run(source, target, d.file("result.mp4"), RetimeDirection::SourceToTarget);
  CHECK(r.frames == 36);
  check_against_target(r.output, target, "VFR target");
  // The retime ran on real time: the map spans the source's 1.3 s, not 36 frames at 30 fps.
  CHECK(r.retime.target_times_s.back() == Approx(measure(target).pts_us.back() * 1e-6).margin(1e-3));
  // Prepared, the same.
  const std::string prepared = d.file("prepared");
  prepare_target(target, prepared, model(), fbtest::detector());
  const ReplayResult p = run(source, prepared, d.file("result_prepared.mp4"), RetimeDirection::SourceToTarget);
  check_against_target(p.output, target, "VFR target, prepared");
}

TEST_CASE("25 fps source into a 30 fps target, and a variable-rate source into a 25 fps target") {
  media_test::TempDir d;
  const std::string t30 = clip(d, "t30", 30, 45, 43, 20, false);
  const std::string s25 = clip(d, "s25", 25, 38, 44, -1, false);
  const ReplayResult a = run(s25, t30, d.file("a.mp4"), RetimeDirection::SourceToTarget);
  check_against_target(a.output, t30, "25 fps source -> 30 fps target");
  const std::string svfr = clip(d, "svfr", 30, 48, 45, -1, true);
  const std::string t25 = clip(d, "t25", 25, 40, 46, 15, false);
  const ReplayResult b = run(svfr, t25, d.file("b.mp4"), RetimeDirection::SourceToTarget);
  check_against_target(b.output, t25, "VFR source -> 25 fps target");
  // Off: the source frame at the target frame's time, by real time (25 vs ~22.5 fps).
  const ReplayResult c = run(svfr, t25, d.file("c.mp4"), RetimeDirection::Off);
  const std::vector<double>& st = c.retime.source_times_s;
  for (size_t k = 0; k < c.retime.map.size(); ++k) {
    const double tk = k / 25.0;
    if (tk > st.back()) break;
    // the chosen source frame is one of the two around the target frame's time
    const auto m = static_cast<size_t>(c.retime.map[k]);
    CHECK(std::abs(st[m] - tk) <= 0.5 * 0.0667 + 1e-6);
  }
  check_against_target(c.output, t25, "VFR source -> 25 fps target, retime off");
}

namespace {
// When the sound first passes 1/10 of full scale, on the file's own clock
// (mono 48 kHz through ffmpeg, which plays the audio from its start time).
double beep_onset_s(const media_test::TempDir& d, const std::string& f) {
  const std::string raw = d.file("beep.s16");
  REQUIRE(ffmpeg("-i " + quote(f) + " -vn -ac 1 -ar 48000 -f s16le " + quote(raw)));
  std::FILE* in = std::fopen(raw.c_str(), "rb");
  REQUIRE(in);
  std::vector<int16_t> s(1 << 20);
  s.resize(std::fread(s.data(), sizeof(int16_t), s.size(), in));
  std::fclose(in);
  const std::string a = ffprobe_entry(f, "a:0", "stream=start_time");
  const double start = a.empty() || a == "N/A" ? 0.0 : std::stod(a);
  for (size_t i = 0; i < s.size(); ++i)
    if (std::abs(s[i]) > 3277) return start + static_cast<double>(i) / 48000.0;
  return -1;
}
}  // namespace

TEST_CASE("a target whose picture starts 0.5 s into its sound keeps a beep on its flash") {
  media_test::TempDir d;
  // 45 frames at 30 fps, frame 24 white; ffmpeg delays the picture by 0.5 s
  // (an MP4 edit list with a leading empty edit, an MPEG-PS whose video
  // stamps start later) under a sound that beeps once, 50 ms of 1 kHz, at
  // 0.5 s + 24/30 s: where a player shows the flash.
  const std::string plain = clip(d, "plain", 30, 45, 47, 24, false);
  CHECK(probe(plain).start_s == 0.0);
  const std::string beep = d.file("beep.wav");
  REQUIRE(ffmpeg("-f lavfi -i \"aevalsrc='if(between(t,1.3,1.35),0.8*sin(2*PI*1000*t),0)':s=48000:d=2.5\" " +
                 quote(beep)));
  const std::string source = clip(d, "source", 30, 40, 48, -1, false);
  for (const char* ext : {".mp4", ".mpg"}) {
    const std::string target = d.file(std::string("delayed") + ext);
    const bool mp4 = ext == std::string(".mp4");
    // (MPEG-PS: frames kept as stamped, not padded from 0 with copies of the first)
    const std::string codecs = mp4 ? "-c:v copy -c:a aac" : "-c:v mpeg1video -q:v 2 -fps_mode passthrough -c:a mp2";
    REQUIRE(ffmpeg("-itsoffset 0.5 -i " + quote(plain) + " -i " + quote(beep) + " -map 0:v -map 1:a " + codecs + " " +
                   quote(target)));
    const VideoInfo ti = probe(target);
    // MP4: the empty edit; MPEG-PS: the muxer's 0.5 s preload on both streams, the delay, its clock's rounding
    if (mp4) CHECK(ti.start_s == Approx(0.5).margin(0.002));
    else CHECK(ti.start_s == Approx(1.0).margin(0.04));
    const ReplayResult r = run(source, target, d.file(std::string("result") + ext + ".mp4"), RetimeDirection::SourceToTarget);
    const Timing t = measure(target), o = measure(r.output);
    const size_t ft = brightest(t), fo = brightest(o);
    const double flash_target = ti.start_s + t.pts_us[ft] * 1e-6, flash_out = o.pts_us[fo] * 1e-6;
    const double beep_target = beep_onset_s(d, target), beep_out = beep_onset_s(d, r.output);
    std::printf("%s target: flash at %.4f s, beep at %.4f s; result: flash at %.4f s, beep at %.4f s (%+.1f ms)\n",
                ext, flash_target, beep_target, flash_out, beep_out, (beep_out - flash_out) * 1e3);
    REQUIRE(beep_target > 0);
    REQUIRE(beep_out > 0);
    if (mp4) CHECK(std::abs(beep_target - flash_target) < 0.5 / 30);  // the input itself in step
    CHECK(fo == ft);
    CHECK(std::abs(beep_out - flash_out) < 0.5 / 30);  // within half a frame (it was 500 ms off)
  }
}
