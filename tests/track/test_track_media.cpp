// Tracking on the real clips of ../shared/media (registered only when it exists).
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <string>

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
