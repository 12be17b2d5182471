// The per-frame model fit, the sequence identity, the state filter and state
// blending (track_internal.h).
#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "pipeline/track/track_internal.h"

namespace facebooth::track_detail {

namespace {
// Rotation relative to frontal as a rotation vector: continuous over the ±60°
// a tracked face turns, so it can be filtered and blended component-wise.
Eigen::Vector3d rotvec(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R * Pose::frontal(1, {0, 0}).R.transpose());
  return aa.angle() * aa.axis();
}
Eigen::Matrix3d from_rotvec(const Eigen::Vector3d& v) {
  const double a = v.norm();
  const Eigen::Matrix3d rel = a > 1e-12 ? Eigen::AngleAxisd(a, v / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
  return rel * Pose::frontal(1, {0, 0}).R;
}
// Markers with the image shift of the identity offsets removed, so the
// attribute fit (linear in the model's weights) sees only the model's part.
Eigen::Matrix2Xd minus_offsets(const Eigen::Matrix2Xd& p, const Identity& id, const Pose& pose,
                               const std::vector<int32_t>& vertices) {
  if (id.offsets.cols() == 0) return p;
  Eigen::Matrix2Xd q = p;
  const Eigen::Matrix<double, 2, 3> sPR = pose.s * pose.R.topRows<2>();
  for (Eigen::Index k = 0; k < q.cols(); ++k) q.col(k) -= sPR * id.offsets.col(vertices[static_cast<size_t>(k)]).cast<double>();
  return q;
}
}  // namespace

Eigen::Matrix3Xd face_points(const FaceModel& model, const Identity& id, const Eigen::VectorXf& expr,
                             const Eigen::VectorXf& vis, const std::vector<int32_t>& vertices) {
  const Eigen::VectorXf f = model.face(Weights{id.w, expr, vis}, vertices);
  Eigen::Matrix3Xd X =
      Eigen::Map<const Eigen::Matrix3Xf>(f.data(), 3, static_cast<Eigen::Index>(vertices.size())).cast<double>();
  if (id.offsets.cols() != 0)
    for (size_t k = 0; k < vertices.size(); ++k) X.col(static_cast<Eigen::Index>(k)) += id.offsets.col(vertices[k]).cast<double>();
  return X;
}

FitResult fit_frame(const FaceModel& model, const Identity& identity, FrameMarkers& markers, int landmark_count,
                    const FitResult* prev, const JawContour* contour, const TrackOptions& options, double iod,
                    int rounds) {
  FitResult r;
  Weights w{identity.w, prev ? prev->expr : model.mean_weights(Attribute::Expression),
            prev ? prev->vis : model.mean_weights(Attribute::Viseme)};
  r.pose = prev ? prev->pose : Pose{};
  bool have_pose = prev != nullptr;
  auto update_contour = [&] {
    if (!contour || landmark_count != kNumLandmarks) return;
    Eigen::VectorXf f = model.face(w);
    if (identity.offsets.cols() != 0)
      f += Eigen::Map<const Eigen::VectorXf>(identity.offsets.data(), identity.offsets.size());
    const auto v = contour->vertices(r.pose, f);
    std::copy(v.begin(), v.end(), markers.vertices.begin());
  };
  if (have_pose) update_contour();
  for (int round = 0; round < std::max(1, rounds); ++round) {
    r.pose = fit_pose(face_points(model, identity, w.expr, w.vis, markers.vertices), markers.points, markers.weights,
                      have_pose ? &r.pose : nullptr);
    if (!have_pose) update_contour();
    have_pose = true;
    const Eigen::Matrix2Xd p = minus_offsets(markers.points, identity, r.pose, markers.vertices);
    for (Attribute a : {Attribute::Expression, Attribute::Viseme}) {
      const AttributeSystem sys = attribute_system_2d(model, a, w, r.pose, markers.vertices, p, markers.weights);
      const Eigen::VectorXf* prior = prev ? &(a == Attribute::Expression ? prev->expr : prev->vis) : nullptr;
      w.of(a) = solve_attribute(model, a, sys, options.ridge, prior, options.expression_prior);
    }
  }
  r.pose = fit_pose(face_points(model, identity, w.expr, w.vis, markers.vertices), markers.points, markers.weights,
                    &r.pose);
  r.expr = w.expr;
  r.vis = w.vis;
  const std::vector<int32_t> lmv(markers.vertices.begin(), markers.vertices.begin() + landmark_count);
  const Eigen::Matrix3Xd X = face_points(model, identity, w.expr, w.vis, lmv);
  const Eigen::Matrix2Xd proj = ((r.pose.s * r.pose.R.topRows<2>()) * X).colwise() + r.pose.t;
  r.rms_px = std::sqrt((proj - markers.points.leftCols(landmark_count)).colwise().squaredNorm().mean());
  r.error_iod = r.rms_px / std::max(iod, 1.0);
  return r;
}

void refine_identity(const FaceModel& model, std::vector<IdentitySample>& samples, Identity& identity,
                     const TrackOptions& options, const JawContour* contour, int rounds) {
  if (samples.empty()) return;
  const Topology& topo = model.topology();
  const int K = model.vertex_count();
  TrackOptions free_fit = options;
  free_fit.expression_prior = 0;
  for (int round = 0; round < rounds; ++round) {
    // (1) identity weights, with the current offsets taken out of the markers.
    AttributeSystem sys;
    for (IdentitySample& s : samples) {
      const std::vector<int32_t> v(s.markers.vertices.begin(), s.markers.vertices.begin() + kNumLandmarks);
      const Eigen::Matrix2Xd p = minus_offsets(s.markers.points.leftCols(kNumLandmarks), identity, s.fit.pose, v);
      sys += attribute_system_2d(model, Attribute::Identity, Weights{identity.w, s.fit.expr, s.fit.vis}, s.fit.pose, v, p,
                                 s.markers.weights.head(kNumLandmarks));
    }
    identity.w = solve_attribute(model, Attribute::Identity, sys, options.identity_ridge);
    for (IdentitySample& s : samples) {
      const FitResult warm = s.fit;
      s.fit = fit_frame(model, identity, s.markers, kNumLandmarks, &warm, contour, free_fit, s.iod, 2);
    }
    if (!(options.identity_offsets > 0)) continue;
    // (3) corrective offsets at the 68 landmark slots' fixed vertices.
    const Identity plain{identity.w, {}};
    Eigen::Matrix3Xd delta = Eigen::Matrix3Xd::Zero(3, kNumLandmarks);
    for (int k = 0; k < kNumLandmarks; ++k) {
      Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
      Eigen::Vector3d atb = Eigen::Vector3d::Zero();
      double scale = 0;
      for (const IdentitySample& s : samples) {
        const int32_t v = s.markers.vertices[static_cast<size_t>(k)];
        const Eigen::Vector3d X = face_points(model, plain, s.fit.expr, s.fit.vis, {v}).col(0);
        const Eigen::Matrix<double, 2, 3> B = s.fit.pose.s * s.fit.pose.R.topRows<2>();
        const Eigen::Vector2d r = s.markers.points.col(k) - (B * X + s.fit.pose.t);
        const double wk = s.markers.weights[k];
        ata += wk * B.transpose() * B;
        atb += wk * B.transpose() * r;
        scale += wk * s.fit.pose.s * s.fit.pose.s;
      }
      // Ridge: depth is weakly observed (only through rotation), so it stays near 0.
      ata.diagonal().array() += options.identity_offsets * scale;
      delta.col(k) = ata.ldlt().solve(atb);
    }
    // Spread over the mesh: Gaussian RBF through the landmark vertices of the mean face.
    const Eigen::VectorXf mean = model.face(model.mean());
    auto pos = [&](int32_t v) { return mean.segment<3>(3 * v).cast<double>(); };
    const double height = (pos(topo.landmarks[19]) - pos(topo.landmarks[8])).norm();
    const double sigma2 = std::pow(options.identity_offset_radius * height, 2);
    Eigen::MatrixXd Phi(kNumLandmarks, kNumLandmarks);
    for (int i = 0; i < kNumLandmarks; ++i)
      for (int j = 0; j < kNumLandmarks; ++j)
        Phi(i, j) = std::exp(-(pos(topo.landmarks[i]) - pos(topo.landmarks[j])).squaredNorm() / (2 * sigma2));
    Phi.diagonal().array() += 1e-3;
    const Eigen::MatrixXd C = Phi.ldlt().solve(delta.transpose());  // 68 × 3
    identity.offsets.resize(3, K);
    for (int v = 0; v < K; ++v) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      for (int j = 0; j < kNumLandmarks; ++j)
        d += C.row(j).transpose() * std::exp(-(pos(v) - pos(topo.landmarks[j])).squaredNorm() / (2 * sigma2));
      identity.offsets.col(v) = d.cast<float>();
    }
    for (IdentitySample& s : samples) {
      const FitResult warm = s.fit;
      s.fit = fit_frame(model, identity, s.markers, kNumLandmarks, &warm, contour, free_fit, s.iod, 2);
    }
  }
}

double landmark_error_iod(const FaceModel& model, const Identity& identity, const FitResult& fit,
                          const FrameMarkers& markers, double iod) {
  const std::vector<int32_t> v(markers.vertices.begin(), markers.vertices.begin() + kNumLandmarks);
  const Eigen::Matrix3Xd X = face_points(model, identity, fit.expr, fit.vis, v);
  double sum = 0;
  for (int i = 0; i < kNumLandmarks; ++i) sum += (fit.pose.project(X.col(i)) - markers.points.col(i)).norm();
  return sum / kNumLandmarks / std::max(iod, 1.0);
}

double inter_ocular(const Landmarks68& lm) {
  cv::Point2f a(0, 0), b(0, 0);
  for (int i = 36; i < 42; ++i) a += lm.pt[static_cast<size_t>(i)];
  for (int i = 42; i < 48; ++i) b += lm.pt[static_cast<size_t>(i)];
  const cv::Point2f d = (a - b) * (1.0f / 6.0f);
  return std::hypot(d.x, d.y);
}

float confidence_from_error(double e) {
  const double c = 1.0 - (e - 0.015) / (0.08 - 0.015);
  return static_cast<float>(std::clamp(c, 0.0, 1.0));
}

StateFilter::StateFilter(const TrackOptions& o)
    : translation_(o.filter_min_cutoff, o.filter_beta),
      scale_(o.filter_min_cutoff, o.filter_beta),
      rotation_(o.filter_min_cutoff, o.filter_beta),
      expr_(o.filter_min_cutoff, o.filter_beta),
      vis_(o.filter_min_cutoff, o.filter_beta) {}

void StateFilter::reset() {
  translation_.reset();
  scale_.reset();
  rotation_.reset();
  expr_.reset();
  vis_.reset();
}

void StateFilter::apply(FitResult& r, double dt, double face_px) {
  // Speeds in face sizes per second (translation), relative change (scale),
  // radians (rotation) and weight units: one beta serves all of them.
  const double fs = 1.0 / std::max(face_px, 1.0);
  r.pose.t = translation_(r.pose.t, dt, fs);
  r.pose.s = std::exp(scale_(Eigen::VectorXd::Constant(1, std::log(std::max(r.pose.s, 1e-12))), dt)[0]);
  r.pose.R = from_rotvec(rotation_(rotvec(r.pose.R), dt));
  r.expr = expr_(r.expr.cast<double>(), dt).cast<float>();
  r.vis = vis_(r.vis.cast<double>(), dt).cast<float>();
}

FitResult blend(const FitResult& a, const FitResult& b, double alpha) {
  FitResult r = a;
  const double u = 1.0 - alpha;
  r.pose.s = u * a.pose.s + alpha * b.pose.s;
  r.pose.t = u * a.pose.t + alpha * b.pose.t;
  const Eigen::Quaterniond qa(a.pose.R), qb(b.pose.R);
  r.pose.R = qa.slerp(alpha, qb).toRotationMatrix();
  r.expr = (static_cast<float>(u) * a.expr + static_cast<float>(alpha) * b.expr).eval();
  r.vis = (static_cast<float>(u) * a.vis + static_cast<float>(alpha) * b.vis).eval();
  r.rms_px = u * a.rms_px + alpha * b.rms_px;
  r.error_iod = u * a.error_iod + alpha * b.error_iod;
  return r;
}

}  // namespace facebooth::track_detail
