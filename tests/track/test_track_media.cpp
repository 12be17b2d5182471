// Tracking on the real clips of ../shared/media (registered only when it exists).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <Eigen/Geometry>

#include "pipeline/media/media.h"
#include "pipeline/track/track.h"

using namespace facebooth;

namespace {
const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}
const LandmarkDetector& detector() {
  static const LandmarkDetector d(FACEBOOTH_DLIB_LANDMARKS);
  return d;
}
std::string media(const std::string& name) { return std::string(FACEBOOTH_SHARED_DIR) + "/media/" + name; }
}  // namespace

TEST_CASE("every ../shared/media clip: the track holds on >= 95 % of frames, landmark error <= 0.03 IOD") {
  for (const char* clip : {"clip_lp_d18_man_greybg_expressions.mp4", "clip_lp_d10_woman_selfie_talking.mp4",
                           "clip_vr_4_woman_bluebg_talking.mp4", "clip_grid_swiz3n_man_bluebg_talking_lowres.mpg"}) {
    const Track t = track_video(media(clip), model(), detector());
    const double held = static_cast<double>(t.tracked_count()) / static_cast<double>(t.frames.size());
    std::printf("%s: %zu frames, held %.1f %%, landmark_error_iod %.4f, mean confidence %.2f\n", clip,
                t.frames.size(), 100 * held, t.mean_landmark_error_iod(), t.mean_confidence());
    CHECK(held >= 0.95);
    CHECK(t.mean_landmark_error_iod() <= 0.03);
  }
}

TEST_CASE("measure: model fit floor on a real frame", "[.measure]") {
  VideoReader r(media("clip_lp_d18_man_greybg_expressions.mp4"));
  Frame f;
  for (int i = 0; i <= 10; ++i) r.read(f);
  LandmarkDetector det = detector().clone();
  const auto faces = det.detect_faces(f.image, 0);
  REQUIRE(!faces.empty());
  const Landmarks68 lm = det.fit(f.image, faces[0]);
  Eigen::Matrix2Xd p(2, 68);
  for (int i = 0; i < 68; ++i) p.col(i) = Eigen::Vector2d(lm.pt[i].x, lm.pt[i].y);
  std::vector<int32_t> v(model().topology().landmarks.begin(), model().topology().landmarks.end());
  const double iod = cv::norm((lm.pt[36] + lm.pt[39]) * 0.5f - (lm.pt[42] + lm.pt[45]) * 0.5f);
  for (float ridge : {1e-1f, 1e-2f, 1e-3f, 1e-4f, 1e-6f}) {
    MarkerFitOptions o;
    o.rounds = 10;
    o.ridge = ridge;
    const MarkerFit fit = fit_markers(model(), v, p, o);
    const Eigen::Matrix2Xd proj = project(fit.pose, model().face(fit.weights), v);
    std::printf("ridge %g: rms %.2f px = %.4f iod;", ridge, fit.rms_px, fit.rms_px / iod);
    for (int g : {0, 17, 27, 36, 48, 60}) {
      const int e = g == 0 ? 17 : g == 17 ? 27 : g == 27 ? 36 : g == 36 ? 48 : g == 48 ? 60 : 68;
      double s = 0;
      for (int i = g; i < e; ++i) s += (proj.col(i) - p.col(i)).norm();
      std::printf(" [%d-%d] %.2f", g, e - 1, s / (e - g));
    }
    std::printf("\n");
  }
}

TEST_CASE("measure: tracker variants", "[.measure2]") {
  const char* clip = std::getenv("CLIP") ? std::getenv("CLIP") : "clip_lp_d18_man_greybg_expressions.mp4";
  VideoReader r(media(clip));
  std::vector<Frame> frames;
  Frame f;
  while (r.read(f) && frames.size() < 150) frames.push_back(f);
  struct V { const char* name; TrackOptions o; };
  std::vector<V> vs;
  TrackOptions base;
  base.identity_offset_radius = 0.1;
  vs.push_back({"r.1", base});
  { TrackOptions o = base; o.filter_min_cutoff = 6; vs.push_back({"cut6", o}); }
  { TrackOptions o = base; o.filter_min_cutoff = 10; vs.push_back({"cut10", o}); }
  { TrackOptions o = base; o.filter_min_cutoff = 6; o.filter_beta = 0.2; vs.push_back({"cut6 b.2", o}); }
  { TrackOptions o = base; o.filter_min_cutoff = 6; o.expression_prior = 0.002f; vs.push_back({"cut6 p.002", o}); }
  for (const V& v : vs) {
    OnlineTracker on(model(), detector().clone(), v.o);
    for (const Frame& fr : frames) on.push(fr);
    const Track a = on.track();
    const Track b = track_frames(frames, 30, model(), detector(), v.o);
    std::printf("%-12s online %.4f (tracked %zu)  offline %.4f (tracked %zu)\n", v.name, a.mean_landmark_error_iod(),
                a.tracked_count(), b.mean_landmark_error_iod(), b.tracked_count());
  }
}

TEST_CASE("measure: static repeated frame", "[.measure3]") {
  VideoReader r(media("clip_lp_d18_man_greybg_expressions.mp4"));
  Frame f;
  for (int i = 0; i <= 10; ++i) r.read(f);
  std::vector<Frame> frames;
  for (int i = 0; i < 30; ++i) frames.push_back({f.image, i * 33333, i});
  for (double off : {0.0, 0.05, 0.001}) {
    TrackOptions o;
    o.identity_offsets = off;
    o.filter = false;
    const Track b = track_frames(frames, 30, model(), detector(), o);
    std::printf("offsets ridge %g: offline %.4f, offsets norm %.3f\n", off, b.mean_landmark_error_iod(),
                b.identity_offsets.size() ? b.identity_offsets.norm() : 0.0);
  }
}

TEST_CASE("the two halves tracked at once agree with one pass: pose within 2 % of the eye distance and 2 degrees") {
  // d10 (448 frames) and vr_4 (199): the second half's tracker starts by
  // detecting the face at the middle frame; the joined sequence is refitted
  // and smoothed as one, so the tracks differ only by what a fresh detection
  // changes in the markers. The bound is below the tracker's own landmark
  // error (~2.5 % of the eye distance on these clips).
  for (const char* clip : {"clip_lp_d10_woman_selfie_talking.mp4", "clip_vr_4_woman_bluebg_talking.mp4"}) {
    TrackOptions one;
    one.parallel = false;
    const Track a = track_video(media(clip), model(), detector(), one);
    const Track b = track_video(media(clip), model(), detector());  // parallel by default
    REQUIRE(a.frames.size() == b.frames.size());
    REQUIRE(a.frames.size() >= 190);
    REQUIRE(a.pts_us == b.pts_us);
    CHECK(a.tracked_count() == b.tracked_count());
    double worst_t = 0, worst_deg = 0, mid_t = 0, sum_t = 0;
    size_t worst_at = 0, n = 0;
    const size_t mid = a.frames.size() / 2;
    for (size_t t = 0; t < a.frames.size(); ++t) {
      if (!a.frames[t].tracked || !b.frames[t].tracked) continue;
      const auto& l = a.frames[t].landmarks.pt;
      const double iod = cv::norm((l[36] + l[39]) * 0.5f - (l[42] + l[45]) * 0.5f);
      const double dt = (a.frames[t].pose.t - b.frames[t].pose.t).norm() / iod;
      sum_t += dt, ++n;
      if (dt > worst_t) worst_at = t;
      const Eigen::AngleAxisd d(a.frames[t].pose.R.transpose() * b.frames[t].pose.R);
      worst_t = std::max(worst_t, dt);
      worst_deg = std::max(worst_deg, d.angle() * 180 / M_PI);
      if (t == mid) mid_t = dt;
    }
    // (Before the middle the on-the-fly passes are the same; the offline steps then differ a little everywhere.)
    double first_half = 0;
    for (size_t t = 0; t + 10 < mid; ++t)
      if (a.frames[t].tracked) {
        const auto& l = a.frames[t].landmarks.pt;
        const double iod = cv::norm((l[36] + l[39]) * 0.5f - (l[42] + l[45]) * 0.5f);
        first_half = std::max(first_half, (a.frames[t].pose.t - b.frames[t].pose.t).norm() / iod);
      }
    std::printf("%s: halves vs one pass: translation / eye distance mean %.4f, worst %.4f at frame %zu of %zu (%.3f at the "
                "middle frame, %.3f before it), worst rotation %.3f deg, landmark error %.4f vs %.4f IOD\n",
                clip, sum_t / static_cast<double>(std::max<size_t>(n, 1)), worst_t, worst_at, a.frames.size(), mid_t,
                first_half, worst_deg, b.mean_landmark_error_iod(), a.mean_landmark_error_iod());
    CHECK(worst_t <= 0.02);
    CHECK(worst_deg <= 2.0);
    CHECK(b.mean_landmark_error_iod() <= a.mean_landmark_error_iod() * 1.05 + 1e-4);
  }
}
