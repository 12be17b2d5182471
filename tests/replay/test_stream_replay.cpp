// The streaming replay (StreamingReplay, replay.h) against replay() on
// generated takes: the same frames out, figures within the tolerances
// docs/composite.md states, the whole-clip result on a take that fits its
// windows, and no output from a replay that does not finish.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"
#include "tests/fixtures/fixture_test_util.h"

using namespace facebooth;
namespace fs = std::filesystem;
using facebooth::fixtures::FixtureSpec;
using facebooth::fixtures::Sequence;

namespace {

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}

std::string tmp(const std::string& name) { return fbtest::temp_file("facebooth-test-stream-replay", name); }

std::string write_video(const Sequence& q, const std::string& name) { return fbtest::write_video(q, tmp(name)); }

struct Clips {
  TrackedClip source, target;
};

// A take and a prepared target of another take of one face (the mouth's timing warped).
Clips make_clips(const std::string& name, int frames, uint64_t seed) {
  FixtureSpec s;
  s.photo = fbtest::require_photo("messi5.jpg");
  s.frames = frames;
  s.seed = seed;
  s.rotation_deg = 5;
  const auto pair = facebooth::fixtures::generate_pair(s, 0.1 * (frames - 1) / s.fps, fbtest::detector());
  const std::string sv = write_video(pair.source, name + "_source.mp4"), tv = write_video(pair.target, name + "_target.mp4");
  Clips c;
  c.source = load_source(sv, model(), fbtest::detector(), nullptr, true);
  const std::string prepared = tmp(name + "_prepared");
  prepare_target(tv, prepared, model(), fbtest::detector());
  c.target = load_target(prepared, model(), fbtest::detector(), true);
  return c;
}

ReplayOptions options() {
  ReplayOptions o;
  o.quiet = true;
  o.audio = AudioChoice::None;
  o.flicker = true;  // the report's figures
  return o;
}

// Per frame, the PSNR of one output against the other (both decoded); the lowest and the mean.
std::pair<double, double> psnr_between(const std::string& a, const std::string& b) {
  VideoReader ra(a), rb(b);
  Frame fa, fb;
  double lowest = 1e9, sum = 0;
  int n = 0;
  while (ra.read(fa) && rb.read(fb)) {
    const double p = std::min(100.0, cv::PSNR(fa.image, fb.image));
    lowest = std::min(lowest, p);
    sum += p;
    ++n;
  }
  return {lowest, n ? sum / n : 0.0};
}

double relative(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-9); }

}  // namespace

TEST_CASE("streaming replay of a 4 s take: every frame out, the figures within the stated tolerance of replay()") {
  Clips c = make_clips("long", 120, 31);
  const ReplayOptions o = options();
  const ReplayResult whole = replay(c.source, c.target, tmp("long_whole.mp4"), o, model());
  const ReplayResult stream = stream_replay_file(c.source, c.target, tmp("long_stream.mp4"), o, StreamOptions{}, model());
  const VideoInfo wi = probe(whole.output), si = probe(stream.output);
  REQUIRE(si.frame_count == wi.frame_count);
  REQUIRE(si.frame_count == static_cast<int64_t>(c.target.track.frames.size()));
  CHECK(si.fps == Approx(wi.fps));
  CHECK(si.width == wi.width);
  const auto [lowest, mean] = psnr_between(stream.output, whole.output);
  // The retime: the same source frame for nearly every output frame, never more than one apart.
  int same = 0, near = 0;
  for (size_t k = 0; k < whole.retime.map.size(); ++k) {
    same += stream.retime.map[k] == whole.retime.map[k];
    near += std::abs(stream.retime.map[k] - whole.retime.map[k]) <= 1;
  }
  const auto m = [](const ReplayResult& r, const char* key) { return r.metrics.count(key) ? r.metrics.at(key) : NAN; };
  std::printf("stream vs whole: PSNR lowest %.1f dB mean %.1f dB; retime same %d / %zu; seam colour difference %.3f / %.3f; "
              "label change %.4f / %.4f; flicker %.4f / %.4f; foreign px %.1f / %.1f\n",
              lowest, mean, same, whole.retime.map.size(), m(stream, "seam_colour_difference"),
              m(whole, "seam_colour_difference"), m(stream, "label_change_rate"), m(whole, "label_change_rate"),
              m(stream, "flicker"), m(whole, "flicker"), m(stream, "source_foreign_composited_px"),
              m(whole, "source_foreign_composited_px"));
  CHECK(near == static_cast<int>(whole.retime.map.size()));
  CHECK(same >= 0.9 * static_cast<double>(whole.retime.map.size()));
  CHECK(mean >= 35);
  // docs/composite.md: within 5 % on the seam colour difference and the
  // flicker, the label change rate within 0.005 absolute, uncovered pixels none.
  CHECK(relative(m(stream, "seam_colour_difference"), m(whole, "seam_colour_difference")) <= 0.05);
  CHECK(relative(m(stream, "flicker"), m(whole, "flicker")) <= 0.05);
  CHECK(std::abs(m(stream, "label_change_rate") - m(whole, "label_change_rate")) <= 0.005);
  CHECK(m(stream, "uncovered_composited") == 0);
  CHECK(m(stream, "source_foreign_composited_px") <= m(whole, "source_foreign_composited_px") + 5);
}

TEST_CASE("streaming replay of a take that fits its windows gives replay()'s composite") {
  Clips c = make_clips("short", 24, 7);
  const ReplayOptions o = options();
  StreamOptions so;
  so.retime_horizon = 200;  // nothing committed, nothing fixed before the take's end
  so.seam_window = 200;
  so.seam_step = 100;
  const ReplayResult whole = replay(c.source, c.target, tmp("short_whole.mp4"), o, model());
  const ReplayResult stream = stream_replay_file(c.source, c.target, tmp("short_stream.mp4"), o, so, model());
  CHECK(stream.retime.map == whole.retime.map);
  const auto [lowest, mean] = psnr_between(stream.output, whole.output);
  std::printf("short take: stream vs whole PSNR lowest %.1f dB mean %.1f dB, label change %.5f / %.5f\n", lowest, mean,
              stream.metrics.at("label_change_rate"), whole.metrics.at("label_change_rate"));
  CHECK(lowest >= 50);
  CHECK(stream.metrics.at("seam_colour_difference") == Approx(whole.metrics.at("seam_colour_difference")).epsilon(1e-3));
  CHECK(stream.metrics.at("label_change_rate") == Approx(whole.metrics.at("label_change_rate")).margin(1e-4));
}

TEST_CASE("streaming replay: options it cannot stream are refused at once, an unfinished one leaves no output") {
  Clips c = make_clips("short", 24, 7);
  ReplayOptions o = options();
  for (auto change : {+[](ReplayOptions& x) { x.retime = RetimeDirection::TargetToSource; },
                      +[](ReplayOptions& x) { x.audio = AudioChoice::Source; },
                      +[](ReplayOptions& x) { x.method = BlendMethod::Classic; }}) {
    ReplayOptions bad = o;
    change(bad);
    CHECK_FALSE(stream_unsupported(bad).empty());
    CHECK_THROWS_AS(StreamingReplay(c.target, c.source.video, 30, tmp("refused.mp4"), bad, StreamOptions{}, model()),
                    Error);
  }
  CHECK_FALSE(fs::exists(tmp("refused.mp4")));
  const std::string out = tmp("aborted.mp4");
  fs::remove(out);
  {
    StreamingReplay s(c.target, c.source.video, 30, out, o, StreamOptions{}, model());
    VideoReader r(c.source.video);
    Frame f;
    for (size_t k = 0; k < 10 && r.read(f); ++k) s.push(f, c.source.track.frames[k], c.source.track.identity);
  }  // destroyed without finish()
  CHECK_FALSE(fs::exists(out));
  // A take with no face: one Error naming it, no output.
  {
    StreamingReplay s(c.target, "/tmp/take-without-face.mp4", 30, out, o, StreamOptions{}, model());
    VideoReader r(c.source.video);
    Frame f;
    FaceState untracked;
    for (size_t k = 0; k < 5 && r.read(f); ++k) s.push(f, untracked, c.source.track.identity);
    CHECK_THROWS_WITH(s.finish(), Catch::Contains("take-without-face.mp4") && Catch::Contains("no face"));
  }
  CHECK_FALSE(fs::exists(out));
}
