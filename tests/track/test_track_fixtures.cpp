// Tracking on generated fixtures with ground truth (fixtures/): pose, mouth,
// jitter, lost faces, key frames.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>

#include "pipeline/track/track.h"
#include "tests/fixtures/fixture_test_util.h"

using namespace facebooth;
using facebooth::fixtures::FixtureSpec;
using facebooth::fixtures::Points68;
using facebooth::fixtures::Sequence;
using facebooth::fixtures::generate;

namespace {

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}

std::vector<Frame> frames_of(const Sequence& q) {
  std::vector<Frame> out;
  for (size_t i = 0; i < q.images.size(); ++i)
    out.push_back({q.images[i], static_cast<int64_t>(std::llround(i * 1e6 / q.spec.fps)), static_cast<int64_t>(i)});
  return out;
}

// In-plane angle of the face's x-axis on screen (degrees, counter-clockwise positive like the fixtures).
double screen_angle(const facebooth::Pose& p) {
  const Eigen::Vector2d ax = (p.R * Eigen::Vector3d::UnitX()).head<2>();
  // Model +x is the subject's left = image right for a frontal face; y is down on screen.
  return -std::atan2(ax.y(), ax.x()) * 180.0 / M_PI;
}

cv::Point2d centroid(const Points68& p) {
  cv::Point2d c(0, 0);
  for (const auto& q : p) c += cv::Point2d(q.x, q.y);
  return c / 68.0;
}

cv::Point2d fitted_centroid(const Track& t, size_t f) {
  const Eigen::Matrix2Xf xy = t.vertices_2d(model(), f);
  cv::Point2d c(0, 0);
  for (int32_t v : model().topology().landmarks) c += cv::Point2d(xy(0, v), xy(1, v));
  return c / 68.0;
}

double angle_diff(double a, double b) { return std::remainder(a - b, 360.0); }

}  // namespace

TEST_CASE("head motion: rotation and translation recovered from a generated clip") {
  FixtureSpec s;
  s.photo = fbtest::require_photo("astronaut.png");
  s.frames = 60;
  s.seed = 3;
  const Sequence q = generate(s, fbtest::detector());
  const Track t = track_frames(frames_of(q), s.fps, model(), fbtest::detector());
  REQUIRE(t.tracked_count() == q.images.size());
  // Relative to frame 0: the photo's own head pose is unknown, its changes are not.
  double rot_max = 0, rot_sum = 0, tr_max = 0, tr_sum = 0;
  const double a0 = screen_angle(t.frames[0].pose);
  const cv::Point2d c0 = fitted_centroid(t, 0), g0 = centroid(q.truth[0].landmarks);
  for (size_t f = 0; f < q.images.size(); ++f) {
    const double want = q.truth[f].pose.rotation_deg - q.truth[0].pose.rotation_deg;
    const double got = angle_diff(screen_angle(t.frames[f].pose), a0);
    rot_max = std::max(rot_max, std::abs(got - want));
    rot_sum += std::abs(got - want);
    const cv::Point2d d = (fitted_centroid(t, f) - c0) - (centroid(q.truth[f].landmarks) - g0);
    tr_max = std::max(tr_max, cv::norm(d));
    tr_sum += cv::norm(d);
  }
  const double n = static_cast<double>(q.images.size());
  std::printf("rotation error mean %.2f max %.2f deg; translation error mean %.2f max %.2f px\n", rot_sum / n, rot_max,
              tr_sum / n, tr_max);
  CHECK(rot_sum / n < 1.0);
  CHECK(rot_max < 2.5);
  CHECK(tr_sum / n < 1.5);
  CHECK(tr_max < 4.0);
}

TEST_CASE("mouth: the tracked opening follows the ground-truth signal (r >= 0.9)") {
  FixtureSpec s;
  s.photo = fbtest::require_photo("astronaut.png");
  s.frames = 75;
  s.seed = 5;
  s.rotation_deg = 4;
  const Sequence q = generate(s, fbtest::detector());
  const Track t = track_frames(frames_of(q), s.fps, model(), fbtest::detector());
  REQUIRE(t.tracked_count() == q.images.size());
  const Topology& topo = model().topology();
  std::vector<double> got, want;
  for (size_t f = 0; f < q.images.size(); ++f) {
    const Eigen::VectorXf face = t.face(model(), f);
    // Model-space inner-lip gap (landmarks 62 ↔ 66): pose-free.
    got.push_back((face.segment<3>(3 * topo.landmarks[62]) - face.segment<3>(3 * topo.landmarks[66])).norm());
    want.push_back(q.truth[f].mouth_open);
  }
  const double r = fbtest::correlation(got, want);
  std::printf("mouth opening correlation r = %.3f\n", r);
  CHECK(r >= 0.9);
}

TEST_CASE("static face: mesh vertices move far less frame to frame than the raw landmarks") {
  FixtureSpec s = FixtureSpec::still();
  s.photo = fbtest::require_photo("astronaut.png");
  s.frames = 40;
  s.noise_sigma = 2.0;
  s.seed = 11;
  const Sequence q = generate(s, fbtest::detector());
  const Track t = track_frames(frames_of(q), s.fps, model(), fbtest::detector());
  REQUIRE(t.tracked_count() == q.images.size());
  double lm_sq = 0, mesh_sq = 0;
  size_t lm_n = 0, mesh_n = 0;
  Eigen::Matrix2Xf prev = t.vertices_2d(model(), 0);
  for (size_t f = 1; f < q.images.size(); ++f) {
    for (int i = 0; i < 68; ++i) {
      const cv::Point2f d = t.frames[f].landmarks.pt[i] - t.frames[f - 1].landmarks.pt[i];
      lm_sq += d.dot(d);
      ++lm_n;
    }
    const Eigen::Matrix2Xf xy = t.vertices_2d(model(), f);
    mesh_sq += (xy - prev).colwise().squaredNorm().sum();
    mesh_n += static_cast<size_t>(xy.cols());
    prev = xy;
  }
  const double lm_rms = std::sqrt(lm_sq / lm_n), mesh_rms = std::sqrt(mesh_sq / mesh_n);
  std::printf("static face: raw landmarks RMS frame-to-frame motion %.3f px, mesh vertices %.3f px\n", lm_rms, mesh_rms);
  CHECK(lm_rms > 0.2);  // the noise makes dlib jitter at all
  CHECK(mesh_rms < 0.4 * lm_rms);
}

TEST_CASE("a face that leaves is marked lost and found again, on the fly, one frame at a time") {
  FixtureSpec s;
  s.photo = fbtest::require_photo("astronaut.png");
  s.frames = 30;
  s.seed = 9;
  const Sequence q = generate(s, fbtest::detector());
  std::vector<Frame> frames = frames_of(q);
  for (size_t f = 10; f < 15; ++f) frames[f].image = cv::Mat(frames[f].image.size(), CV_8UC3, cv::Scalar(90, 90, 90));
  OnlineTracker on(model(), fbtest::detector().clone());
  int lost = 0;
  for (size_t f = 0; f < frames.size(); ++f) {
    const FaceState& st = on.push(frames[f]);
    if (f >= 10 && f < 15) lost += !st.tracked;
    if (f < 10 || f >= 16) CHECK(st.tracked);
  }
  CHECK(lost == 5);
  const Track t = on.track();
  CHECK(t.frames.size() == frames.size());
  CHECK(t.frames[15].detected);  // re-detected after the gap
  CHECK(t.fps == Approx(s.fps).epsilon(0.01));
}

TEST_CASE("key frames pin their frames and bridge a lost stretch between them") {
  FixtureSpec s;
  s.photo = fbtest::require_photo("astronaut.png");
  s.frames = 40;
  s.seed = 4;
  const Sequence q = generate(s, fbtest::detector());
  std::vector<Frame> frames = frames_of(q);
  for (size_t f = 20; f < 25; ++f) frames[f].image = cv::Mat(frames[f].image.size(), CV_8UC3, cv::Scalar(90, 90, 90));
  std::vector<Keyframe> keys;
  for (int k : {17, 27}) {
    Keyframe kf;
    kf.frame = k;
    kf.landmarks = q.truth[static_cast<size_t>(k)].landmarks;
    keys.push_back(kf);
  }
  const Track t = track_frames(frames, s.fps, model(), fbtest::detector(), {}, keys);
  CHECK(t.frames[17].keyframe);
  CHECK(t.frames[27].keyframe);
  // The bridged frames are tracked and lie between the two key frames' positions.
  double worst = 0;
  for (size_t f = 20; f < 25; ++f) {
    REQUIRE(t.frames[f].tracked);
    const double a = (static_cast<double>(f) - 17) / 10.0;
    const cv::Point2d want = (1 - a) * fitted_centroid(t, 17) + a * fitted_centroid(t, 27);
    worst = std::max(worst, cv::norm(fitted_centroid(t, f) - want));
  }
  // Truth moves smoothly; the fitted key frames follow their markers.
  const double key_err = cv::norm(fitted_centroid(t, 17) - centroid(q.truth[17].landmarks));
  std::printf("key frame centroid error %.2f px; bridged frames off the interpolation by %.2f px at most\n", key_err,
              worst);
  CHECK(key_err < 1.5);
  CHECK(worst < 2.0);
}
