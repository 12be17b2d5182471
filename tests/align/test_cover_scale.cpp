// Features at the right scale. The same face seen by a
// close-up wide-angle camera (a selfie) and by a long lens, each fitted under
// the scaled-orthographic camera; transferring the close-up onto the long-lens
// shot must keep the features (eye spacing, eye width, nose-to-mouth) at the
// target's size.
#include <catch2/catch.hpp>

#include <cmath>

#include "pipeline/align/align.h"

using namespace facebooth;

namespace {

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}

// The 68 landmark vertices of `face` seen by a pinhole camera `distance`
// (model units) in front of the face, scaled so the face is ~300 px high.
Eigen::Matrix2Xd perspective_markers(const Eigen::VectorXf& face, const Topology& topo, double distance) {
  double lo = 1e30, hi = -1e30;
  for (int32_t v : topo.landmarks) lo = std::min<double>(lo, face(3 * v + 1)), hi = std::max<double>(hi, face(3 * v + 1));
  const double focal = 300.0 * distance / (hi - lo);
  Eigen::Matrix2Xd p(2, 68);
  for (int i = 0; i < 68; ++i) {
    const Eigen::Vector3d X = face.segment<3>(3 * topo.landmarks[static_cast<size_t>(i)]).cast<double>();
    const double depth = distance - X.z();  // +z points at the camera
    p(0, i) = 320 + focal * X.x() / depth;
    p(1, i) = 240 - focal * X.y() / depth;
  }
  return p;
}

Eigen::VectorXf fitted_identity_face(const Eigen::Matrix2Xd& markers) {
  const FaceModel& m = model();
  std::vector<int32_t> vs(m.topology().landmarks.begin(), m.topology().landmarks.end());
  MarkerFitOptions o;
  o.rounds = 6;
  const MarkerFit fit = fit_markers(m, vs, markers, o);
  Weights neutral = m.mean();
  neutral.id = fit.weights.id;
  return m.face(neutral);
}

double dist(const Eigen::VectorXf& f, int32_t a, int32_t b) { return (f.segment<3>(3 * a) - f.segment<3>(3 * b)).norm(); }

struct Features {
  double iod, eye, nose_mouth;
};
Features features(const Eigen::VectorXf& f, const Topology& t) {
  auto lm = [&](int i) { return t.landmarks[static_cast<size_t>(i)]; };
  return {dist(f, lm(39), lm(42)) + dist(f, lm(36), lm(45)), dist(f, lm(36), lm(39)) + dist(f, lm(42), lm(45)),
          dist(f, lm(33), lm(51))};
}

// The alternative measure: the extent of the inner features (17–67).
double feature_scale(const Topology& topo, const Eigen::VectorXf& s, const Eigen::VectorXf& t) {
  const std::vector<int32_t> vs(topo.landmarks.begin() + 17, topo.landmarks.end());
  auto extent = [&](const Eigen::VectorXf& f) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int32_t v : vs) c += f.segment<3>(3 * v).cast<double>();
    c /= static_cast<double>(vs.size());
    double sq = 0;
    for (int32_t v : vs) sq += (f.segment<3>(3 * v).cast<double>() - c).squaredNorm();
    return std::sqrt(sq / static_cast<double>(vs.size()));
  };
  return extent(t) / extent(s);
}

}  // namespace

TEST_CASE("cover scale: a close-up wide-angle face transferred onto a long-lens shot keeps its features' size") {
  const FaceModel& m = model();
  const Topology& topo = m.topology();
  Weights person = m.mean();
  person.id(1) += 0.5f * std::abs(person.id(0)) + 0.02f;  // not the mean face
  const Eigen::VectorXf truth = m.face(person);
  double lo = 1e30, hi = -1e30;
  for (int32_t v : topo.landmarks) lo = std::min<double>(lo, truth(3 * v + 1)), hi = std::max<double>(hi, truth(3 * v + 1));
  const double height = hi - lo;
  // Selfie: the camera 1.5 face heights away (~25 cm); film: 40 face heights (a long lens).
  const Eigen::VectorXf selfie = fitted_identity_face(perspective_markers(truth, topo, 1.5 * height));
  const Eigen::VectorXf film = fitted_identity_face(perspective_markers(truth, topo, 40 * height));
  const double k = cover_scale(topo, selfie, film);
  const Features fs = features(selfie, topo), ft = features(film, topo);
  const double k_feat = feature_scale(topo, selfie, film);
  const double iod = k * fs.iod / ft.iod, eye = k * fs.eye / ft.eye, nm = k * fs.nose_mouth / ft.nose_mouth;
  const double iod_feat = k_feat * fs.iod / ft.iod, nm_feat = k_feat * fs.nose_mouth / ft.nose_mouth;
  INFO("scale " << k << " (feature-extent scale " << k_feat << "); transferred / target: eye spacing " << iod
                << " (feature scale: " << iod_feat << "), eye width " << eye << ", nose-mouth " << nm << " ("
                << nm_feat << ")");
  // The outline scale keeps the features at the target's size: no magnification.
  CHECK(std::abs(iod - 1) < 0.03);
  CHECK(std::abs(nm - 1) < 0.03);
  // The eye opening is narrowed a little by the fit itself (the model's
  // identity space cannot bend to a perspective view), never magnified.
  CHECK(eye > 0.9);
  CHECK(eye < 1.02);
  // The inner features' extent would shrink them: the nose, nearest the lens, is magnified most.
  CHECK(iod_feat < iod - 0.03);
  CHECK(std::abs(nm_feat - 1) > std::abs(nm - 1));
}
