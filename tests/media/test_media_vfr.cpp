// Variable frame rate: probe tells it and gives the
// average rate, the reader gives the container's timestamps, the writer keeps
// given timestamps. ffmpeg makes the VFR clips (every 4th frame dropped,
// timestamps kept) and ffprobe measures.
#include <catch2/catch.hpp>

#include <algorithm>
#include <sstream>

#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "tests/media/media_test_util.h"

using namespace facebooth;
using namespace media_test;

namespace {

// ffprobe's video presentation times (s), display order, from the first.
std::vector<double> ffprobe_pts(const std::string& f) {
  std::istringstream in(run("ffprobe -v error -select_streams v:0 -show_entries packet=pts_time -of csv=p=0 " +
                            quote(f) + " 2>/dev/null")
                            .out);
  std::vector<double> t;
  for (std::string line; std::getline(in, line);)
    if (!line.empty() && line != "N/A") t.push_back(std::stod(line));
  std::sort(t.begin(), t.end());
  const double first = t.empty() ? 0 : t.front();
  for (double& x : t) x -= first;
  return t;
}

// A 60-frame 30 fps clip, then every 4th frame (n = 0, 4, 8, …) dropped
// keeping the others' times: 45 frames over 2 s, the container saying 30/1.
std::string make_vfr(const TempDir& d) {
  const std::string cfr = d.file("cfr.mp4"), vfr = d.file("vfr.mp4");
  {
    VideoWriterOptions o;
    o.fps = 30;
    VideoWriter w(cfr, 160, 120, o);
    for (int i = 0; i < 60; ++i) w.write(synthetic_frame(i, 160, 120));
    w.finish();
  }
  REQUIRE(ffmpeg("-i " + quote(cfr) + " -vf \"select='mod(n\\,4)'\" -fps_mode passthrough -c:v libx264 " + quote(vfr)));
  return vfr;
}

}  // namespace

TEST_CASE("probe and VideoReader: a variable frame rate is told, averaged, and its times are the container's") {
  TempDir d;
  const std::string vfr = make_vfr(d);
  const VideoInfo v = probe(vfr);
  CHECK(v.variable_frame_rate);
  CHECK(v.frame_count == 45);
  const double ff_duration = std::stod(ffprobe_entry(vfr, "v:0", "stream=duration"));
  CHECK(v.duration_s == Approx(ff_duration).margin(1e-3));
  CHECK(v.fps == Approx(45 / ff_duration).epsilon(1e-3));  // ~22.9, not the container's 30
  const std::vector<double> want = ffprobe_pts(vfr);
  REQUIRE(want.size() == 45);
  VideoReader r(vfr);
  Frame f;
  std::vector<int64_t> got;
  while (r.read(f)) got.push_back(f.pts_us);
  REQUIRE(got.size() == want.size());
  double worst = 0;
  for (size_t i = 0; i < got.size(); ++i) worst = std::max(worst, std::abs(got[i] * 1e-6 - want[i]));
  std::printf("VFR reader: %zu frames, fps %.3f (average), worst timestamp error %.6f s\n", got.size(), v.fps, worst);
  CHECK(worst < 1e-4);  // the last frames too (a decoder guesses those)

  // Constant-rate clips stay constant, at their own rate.
  const VideoInfo c = probe(d.file("cfr.mp4"));
  CHECK_FALSE(c.variable_frame_rate);
  CHECK(c.fps == Approx(30));
}

TEST_CASE("VideoWriter keeps given timestamps: a variable-rate clip round-trips frame for frame") {
  TempDir d;
  // Intervals of 33, 67 and 100 ms, as a stuttering phone writes them.
  std::vector<int64_t> pts{0};
  for (int i = 1; i < 40; ++i) pts.push_back(pts.back() + (i % 5 == 0 ? 100000 : i % 3 == 0 ? 66667 : 33333));
  const int64_t end_us = pts.back() + 33333;
  const std::string out = d.file("ts.mp4");
  VideoWriterOptions o;
  o.variable_frame_rate = true;
  o.fps = 40 / (end_us * 1e-6);
  VideoWriter w(out, 160, 120, o);
  CHECK_THROWS_WITH(w.write(synthetic_frame(0, 160, 120)), Catch::Contains("no timestamp"));
  for (size_t i = 0; i < pts.size(); ++i) w.write(synthetic_frame(static_cast<int>(i), 160, 120), pts[i]);
  CHECK_THROWS_WITH(w.write(synthetic_frame(0, 160, 120), pts.back()), Catch::Contains("not after"));
  CHECK(w.finish(end_us) == 40);
  const std::vector<double> got = ffprobe_pts(out);
  REQUIRE(got.size() == pts.size());
  double worst = 0;
  for (size_t i = 0; i < got.size(); ++i) worst = std::max(worst, std::abs(got[i] - pts[i] * 1e-6));
  const double duration = std::stod(ffprobe_entry(out, "v:0", "stream=duration"));
  std::printf("VFR writer: worst timestamp error %.6f s, duration %.4f s (clip %.4f s)\n", worst, duration,
              end_us * 1e-6);
  CHECK(worst < 2e-5);  // the 90 kHz track clock
  CHECK(std::abs(duration - end_us * 1e-6) < 1.0 / o.fps);  // within a frame
  const VideoInfo v = probe(out);
  CHECK(v.variable_frame_rate);
  CHECK(v.frame_count == 40);
  // A fixed-rate writer refuses timestamps.
  VideoWriter fixed(d.file("fixed.mp4"), 160, 120, VideoWriterOptions{});
  CHECK_THROWS_WITH(fixed.write(synthetic_frame(0, 160, 120), 0), Catch::Contains("fixed rate"));
}
