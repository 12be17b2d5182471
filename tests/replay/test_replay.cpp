// End to end on generated fixtures: retime recovered, self-replacement PSNR,
// the temporal seam against its comparators, outputs and bad inputs.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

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

std::string tmp(const std::string& name) { return fbtest::temp_file("facebooth-test-replay", name); }

std::string write_video(const Sequence& q, const std::string& name) { return fbtest::write_video(q, tmp(name)); }

FixtureSpec spec(const std::string& photo, uint64_t seed, int frames) {
  FixtureSpec s;
  s.photo = fbtest::require_photo(photo);
  s.frames = frames;
  s.seed = seed;
  s.rotation_deg = 5;
  return s;
}

}  // namespace

TEST_CASE("self-replacement reproduces the target inside the face (PSNR >= 40 dB)") {
  const FixtureSpec s = spec("astronaut.png", 22, 30);
  const Sequence q = facebooth::fixtures::generate(s, fbtest::detector());
  const std::string v = write_video(q, "self.mp4");
  TrackedClip src = load_source(v, model(), fbtest::detector(), nullptr, true);
  TrackedClip tgt = load_target(v, model(), fbtest::detector(), true);
  ReplayOptions o;
  o.quiet = true;
  o.audio = AudioChoice::None;
  o.flicker = true;
  const ReplayResult r = replay(src, tgt, tmp("self_out.mp4"), o, model());
  std::printf("self-replacement: PSNR in face %.2f dB, flicker %.3f\n", r.metrics.at("psnr_face"), r.metrics.at("flicker"));
  CHECK(r.frames == static_cast<int64_t>(q.images.size()));
  CHECK(r.metrics.at("psnr_face") >= 40.0);
  for (size_t k = 0; k < r.retime.map.size(); ++k) CHECK(r.retime.map[k] == static_cast<int>(k));
  // With debug PNGs of two frames (their alignment not kept but redone, the
  // source frame decoded again for seam_source_N.png): the same result.
  o.debug_dir = tmp("self_debug");
  o.debug_frames = {0, 10};
  const ReplayResult d = replay(src, tgt, tmp("self_out_debug.mp4"), o, model());
  CHECK(d.metrics.at("psnr_face") == r.metrics.at("psnr_face"));
  CHECK(d.metrics.at("flicker") == r.metrics.at("flicker"));
  for (const char* f : {"seam_", "seam_source_", "pasted_", "aligned_", "membrane_", "valid_", "result_"})
    for (const char* n : {"0", "10"}) CHECK(fs::exists(o.debug_dir + "/" + f + n + ".png"));
}

TEST_CASE("a second take: the temporal seam against mask-boundary and per-frame seams, and the classic swap") {
  // Two takes of one face with their own head motion and mouth timing (a
  // multi-take montage): the seam can find where they agree, the mask boundary cannot.
  const auto pair = facebooth::fixtures::generate_pair(spec("messi5.jpg", 23, 45), 0.1, fbtest::detector());
  const Sequence& a = pair.source;
  const Sequence& b = pair.target;
  const std::string sv = write_video(a, "astro.mp4"), tv = write_video(b, "messi.mp4");
  TrackedClip src = load_source(sv, model(), fbtest::detector(), nullptr, true);
  const std::string prepared = tmp("messi_prepared");
  prepare_target(tv, prepared, model(), fbtest::detector());
  TrackedClip tgt = load_target(prepared, model(), fbtest::detector(), true);
  std::map<BlendMethod, ReplayResult> r;
  for (BlendMethod m : {BlendMethod::Seam, BlendMethod::MaskSeam, BlendMethod::FrameSeam, BlendMethod::Classic}) {
    ReplayOptions o;
    o.quiet = true;
    o.method = m;
    o.audio = AudioChoice::None;
    o.retime = RetimeDirection::SourceToTarget;
    o.core_rings = 0;  // two takes of one person: the seam free up to the features
    o.flicker = true;
    r[m] = replay(src, tgt, tmp(std::string("cmp_") + to_string(m) + ".mp4"), o, model());
    const VideoInfo info = probe(r[m].output);
    CHECK(info.frame_count == static_cast<int64_t>(b.images.size()));
    CHECK(info.fps == Approx(b.spec.fps));
    CHECK_FALSE(info.audio);
    std::printf("%-8s seam colour diff %6.2f  label change %.4f  flicker %.3f\n", to_string(m),
                r[m].metrics.count("seam_colour_difference") ? r[m].metrics.at("seam_colour_difference") : -1.0,
                r[m].metrics.count("label_change_rate") ? r[m].metrics.at("label_change_rate") : -1.0,
                r[m].metrics.at("flicker"));
  }
  const auto& seam = r[BlendMethod::Seam].metrics;
  // The seam finds where the takes agree better than the mask boundary does.
  // (≤ 0.9, not 0.5 as with point samples: the colours are patch medians now,
  // which take the pixel noise out of the mask boundary's figure too, and the
  // brows are in the default core, so the seam has a ring less to choose
  // from. Measured 0.83–0.88. ≤ 0.95 since the source's hair reaching in from
  // the edge is kept on the target side for every method: that
  // takes out the worst stretch of the mask boundary, so the comparator got
  // better — 5.97 → 5.56 — while the seam's own figure improved too, 5.28 →
  // 5.23; measured 0.94.)
  CHECK(seam.at("seam_colour_difference") <= 0.95 * r[BlendMethod::MaskSeam].metrics.at("seam_colour_difference"));
  CHECK(seam.at("label_change_rate") <= 0.01);
  CHECK(seam.at("label_change_rate") <= r[BlendMethod::FrameSeam].metrics.at("label_change_rate"));
}

TEST_CASE("the blend pass's kept alignments give the frames a second alignment gives, whatever the budget") {
  // ReplayOptions::keep_aligned_bytes: all kept (the default), none (every
  // frame aligned again in the blend pass) and about half: the same pixels.
  const auto pair = facebooth::fixtures::generate_pair(spec("messi5.jpg", 41, 24), 0.1, fbtest::detector());
  const std::string sv = write_video(pair.source, "kept_source.mp4"), tv = write_video(pair.target, "kept_target.mp4");
  TrackedClip src = load_source(sv, model(), fbtest::detector(), nullptr, true);
  TrackedClip tgt = load_target(tv, model(), fbtest::detector(), true);
  auto frames_of = [](const std::string& video) {
    std::vector<cv::Mat> out;
    VideoReader reader(video);
    for (Frame f; reader.read(f);) out.push_back(f.image.clone());
    return out;
  };
  auto run = [&](size_t budget, const std::string& name) {
    ReplayOptions o;
    o.quiet = true;
    o.audio = AudioChoice::None;
    o.keep_aligned_bytes = budget;
    o.crf = 0;  // lossless: a frame that differs is seen as itself, not spread by the encoder
    return replay(src, tgt, tmp(name), o, model());
  };
  const ReplayResult all = run(ReplayOptions{}.keep_aligned_bytes, "kept_all.mp4");
  const ReplayResult none = run(0, "kept_none.mp4");
  const ReplayResult half = run(static_cast<size_t>(all.metrics.at("kept_aligned_mb") * (1 << 20) / 2), "kept_half.mp4");
  const double frames = static_cast<double>(all.frames);
  INFO("kept frames: all " << all.metrics.at("kept_aligned_frames") << ", half " << half.metrics.at("kept_aligned_frames")
                           << ", none " << none.metrics.at("kept_aligned_frames") << " of " << frames);
  CHECK(all.metrics.at("kept_aligned_frames") >= frames - 2);  // every tracked pair
  CHECK(none.metrics.at("kept_aligned_frames") == 0);
  CHECK(half.metrics.at("kept_aligned_frames") > 0.3 * frames);
  CHECK(half.metrics.at("kept_aligned_frames") < 0.7 * frames);
  const std::vector<cv::Mat> a = frames_of(all.output), n = frames_of(none.output), h = frames_of(half.output);
  REQUIRE(a.size() == static_cast<size_t>(frames));
  REQUIRE(n.size() == a.size());
  REQUIRE(h.size() == a.size());
  int differ = 0;
  for (size_t k = 0; k < a.size(); ++k) differ += cv::norm(a[k], n[k], cv::NORM_INF) > 0 || cv::norm(a[k], h[k], cv::NORM_INF) > 0;
  CHECK(differ == 0);
}

TEST_CASE("a target that repeats frames (a lower rate padded) gets the same composite on each repeat") {
  // A 25 fps film taken up to 30 by repeating frames holds still every few
  // frames; the new face must hold with it, not move on where the film does not.
  FixtureSpec ts = spec("messi5.jpg", 31, 32);
  Sequence target = facebooth::fixtures::generate(ts, fbtest::detector());
  std::vector<size_t> repeats;
  for (size_t k = 3; k < target.images.size(); k += 4) {
    target.images[k] = target.images[k - 1].clone();
    repeats.push_back(k);
  }
  const Sequence source = facebooth::fixtures::generate(spec("astronaut.png", 32, 32), fbtest::detector());
  const std::string tv = write_video(target, "repeats_target.mp4"), sv = write_video(source, "repeats_source.mp4");
  TrackedClip src = load_source(sv, model(), fbtest::detector(), nullptr, true);
  TrackedClip tgt = load_target(tv, model(), fbtest::detector(), true);
  auto frames_of = [](const std::string& video) {
    std::vector<cv::Mat> out;
    VideoReader reader(video);
    for (Frame f; reader.read(f);) out.push_back(f.image.clone());
    return out;
  };
  // Mean absolute grey difference between result frames k and k - 1 inside the target's face.
  auto step = [&](const std::vector<cv::Mat>& v, size_t k) {
    const auto& pt = tgt.track.frames[k].landmarks.pt;
    const cv::Rect box = cv::boundingRect(std::vector<cv::Point2f>(pt.begin(), pt.end())) &
                         cv::Rect(0, 0, v[k].cols, v[k].rows);
    cv::Mat a, b, d;
    cv::cvtColor(v[k](box), a, cv::COLOR_BGR2GRAY);
    cv::cvtColor(v[k - 1](box), b, cv::COLOR_BGR2GRAY);
    cv::absdiff(a, b, d);
    return cv::mean(d)[0];
  };
  std::map<bool, ReplayResult> r;
  std::map<bool, double> repeat_step;
  for (bool hold : {true, false}) {
    ReplayOptions o;
    o.quiet = true;
    o.audio = AudioChoice::None;
    o.hold_repeated_frames = hold;
    o.flicker = true;
    r[hold] = replay(src, tgt, tmp(hold ? "repeats_held.mp4" : "repeats_fresh.mp4"), o, model());
    const std::vector<cv::Mat> v = frames_of(r[hold].output);
    REQUIRE(v.size() == target.images.size());
    double sum = 0;
    for (size_t k : repeats) sum += step(v, k);
    repeat_step[hold] = sum / static_cast<double>(repeats.size());
    std::printf("hold %d: held %g frames, result step on the repeats %.3f levels, flicker %.3f\n", hold ? 1 : 0,
                r[hold].metrics.at("held_frames"), repeat_step[hold], r[hold].metrics.at("flicker"));
  }
  // Every repeat is found (the encoded repeat differs from its original by codec noise only) and nothing else.
  CHECK(r[true].metrics.at("held_frames") == static_cast<double>(repeats.size()));
  CHECK(r[false].metrics.at("held_frames") == 0);
  // On the repeats the result stands as still as the target (the encoder's own noise), and stiller than without.
  CHECK(repeat_step[true] < 0.5);
  CHECK(repeat_step[true] < 0.5 * repeat_step[false]);
  CHECK(r[true].metrics.at("flicker") < r[false].metrics.at("flicker"));
  CHECK(r[true].metrics.at("uncovered_composited") == 0);
}

TEST_CASE("bad inputs: one Error naming the file, and no output left behind") {
  TrackedClip src;
  CHECK_THROWS_WITH(load_source(tmp("nope.mp4"), model(), fbtest::detector(), nullptr, true),
                    Catch::Contains("nope.mp4"));
  const std::string empty_dir = tmp("not_prepared");
  fs::create_directories(empty_dir);
  CHECK_THROWS_WITH(load_target(empty_dir, model(), fbtest::detector(), true),
                    Catch::Contains("not_prepared") && Catch::Contains("not a prepared target"));
  CHECK_THROWS_WITH(parse_audio_choice("loud"), Catch::Contains("loud"));
  CHECK_THROWS_WITH(parse_blend_method("magic"), Catch::Contains("magic"));
  CHECK_THROWS_WITH(parse_retime_direction("sideways"), Catch::Contains("sideways"));
  // A source without a face: the error names it and no result appears.
  FixtureSpec s = spec("astronaut.png", 25, 10);
  const Sequence q = facebooth::fixtures::generate(s, fbtest::detector());
  Sequence blank = q;
  for (cv::Mat& im : blank.images) im = cv::Mat(im.size(), CV_8UC3, cv::Scalar(120, 120, 120));
  const std::string bv = write_video(blank, "blank.mp4");
  CHECK_THROWS_WITH(load_source(bv, model(), fbtest::detector(), nullptr, true),
                    Catch::Contains("blank.mp4") && Catch::Contains("no face"));
}
