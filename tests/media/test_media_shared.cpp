// fb_media on the real clips in ../shared/media (never copied into the repo).
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include "pipeline/media/media.h"
#include "tests/media/media_test_util.h"

using namespace facebooth;
using namespace media_test;

namespace {

std::vector<std::string> shared_clips() {
  std::vector<std::string> files;
  const fs::path dir = fs::path(FACEBOOTH_SHARED_DIR) / "media";
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string ext = e.path().extension().string();
    if (ext == ".mp4" || ext == ".mpg") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

double ratio(const std::string& r) {  // "30000/1001" -> 29.97
  const auto slash = r.find('/');
  return slash == std::string::npos ? std::stod(r) : std::stod(r.substr(0, slash)) / std::stod(r.substr(slash + 1));
}

}  // namespace

TEST_CASE("shared clips: probe agrees with ffprobe and the reader decodes every frame") {
  const auto files = shared_clips();
  REQUIRE(files.size() >= 4);
  for (const std::string& f : files) {
    INFO(f);
    const long long ref = ffprobe_frame_count(f);
    REQUIRE(ref > 0);
    const VideoInfo info = probe(f);
    CHECK(info.frame_count == ref);
    CHECK(info.width == std::stoi(ffprobe_entry(f, "v:0", "stream=width")));
    CHECK(info.height == std::stoi(ffprobe_entry(f, "v:0", "stream=height")));
    CHECK(info.fps == Approx(ratio(ffprobe_entry(f, "v:0", "stream=r_frame_rate"))).epsilon(1e-4));
    CHECK(info.codec == ffprobe_entry(f, "v:0", "stream=codec_name"));
    // Some clips have no sound (d13): probe must say so, as ffprobe does.
    const std::string audio_codec = ffprobe_entry(f, "a:0", "stream=codec_name");
    REQUIRE(info.audio.has_value() == !audio_codec.empty());
    if (info.audio) {
      CHECK(info.audio->codec == audio_codec);
      CHECK(info.audio->sample_rate == std::stoi(ffprobe_entry(f, "a:0", "stream=sample_rate")));
      CHECK(info.audio->channels == std::stoi(ffprobe_entry(f, "a:0", "stream=channels")));
      // Within one audio frame (1152 samples of MP2, 1024 of AAC).
      CHECK(info.audio->duration_s == Approx(std::stod(ffprobe_entry(f, "a:0", "stream=duration"))).margin(0.03));
    }

    VideoReader rd(f);
    Frame fr;
    long long got = 0;
    int64_t last = -1;
    while (rd.read(fr)) {
      CHECK(fr.pts_us > last);
      last = fr.pts_us;
      ++got;
    }
    CHECK(got == ref);
  }
}

TEST_CASE("shared clips: `facebooth probe --json` prints ffprobe's frame count") {
  const std::string bin = std::string(FACEBOOTH_BIN_DIR) + "/facebooth";
  // test_media depends on facebooth (tests/media/CMakeLists.txt): a missing binary is a failure.
  REQUIRE(fs::exists(bin));
  const std::string f = shared_clips().front();
  const RunResult r = run(quote(bin) + " probe --json " + quote(f));
  REQUIRE(r.status == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["frame_count"].get<long long>() == ffprobe_frame_count(f));
  CHECK(j["path"] == f);
  CHECK(j["audio"].is_object());
  const RunResult bad = run(quote(bin) + " probe /nonexistent/x.mp4 2>&1");
  CHECK(bad.status == 1);
  CHECK(trim(bad.out) == "facebooth: /nonexistent/x.mp4: file does not exist");
}
