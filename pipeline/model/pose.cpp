// Scaled-orthographic pose and the 2D marker fits of §4 ("Initialization").
#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <cmath>

#include "pipeline/common/error.h"
#include "pipeline/model/model.h"

namespace facebooth {

Eigen::VectorXf ridge_solve_for_fit(const Eigen::MatrixXf& ata, const Eigen::VectorXf& atg,
                                    const Eigen::VectorXf& mean, float ridge, const Eigen::VectorXf* prior = nullptr,
                                    float prior_weight = 0);  // tensor.cpp

Pose Pose::frontal(double s, Eigen::Vector2d t) {
  Pose p;
  p.s = s;
  p.R = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  p.t = t;
  return p;
}

Eigen::Vector2d Pose::project(const Eigen::Vector3d& X) const { return s * (R * X).head<2>() + t; }

Eigen::Vector3d Pose::euler_deg() const {
  const Eigen::Matrix3d r0 = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d head = r0.transpose() * R;  // rotation of the head in the model frame
  // head = Ry(yaw) · Rx(pitch) · Rz(roll).
  const double pitch = std::asin(std::clamp(-head(1, 2), -1.0, 1.0));
  const double yaw = std::atan2(head(0, 2), head(2, 2));
  const double roll = std::atan2(head(1, 0), head(1, 1));
  return Eigen::Vector3d(yaw, pitch, roll) * (180.0 / M_PI);
}

Eigen::Matrix2Xd project(const Pose& pose, const Eigen::VectorXf& face, const std::vector<int32_t>& vertices) {
  Eigen::Matrix2Xd out(2, vertices.size());
  for (size_t i = 0; i < vertices.size(); ++i) {
    const Eigen::Vector3d X = face.segment<3>(3 * vertices[i]).cast<double>();
    out.col(static_cast<Eigen::Index>(i)) = pose.project(X);
  }
  return out;
}

namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Linear affine camera p = A X + t, then the nearest scaled rotation.
Pose pose_from_affine(const Eigen::Matrix3Xd& X, const Eigen::Matrix2Xd& p, const Eigen::VectorXd& w) {
  const Eigen::Index n = X.cols();
  Eigen::MatrixXd M(n, 4);
  M.leftCols<3>() = X.transpose();
  M.col(3).setOnes();
  const Eigen::VectorXd sw = w.array().sqrt();
  const Eigen::MatrixXd Mw = sw.asDiagonal() * M;
  const Eigen::Matrix4d lhs = Mw.transpose() * Mw + 1e-12 * Eigen::Matrix4d::Identity();
  Eigen::Matrix<double, 2, 4> P;
  for (int c = 0; c < 2; ++c) {
    const Eigen::VectorXd rhs = Mw.transpose() * (sw.asDiagonal() * p.row(c).transpose());
    P.row(c) = lhs.ldlt().solve(rhs).transpose();
  }
  const Eigen::Matrix<double, 2, 3> A = P.leftCols<3>();
  Eigen::JacobiSVD<Eigen::Matrix<double, 2, 3>> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Pose pose;
  pose.s = 0.5 * (svd.singularValues()(0) + svd.singularValues()(1));
  const Eigen::Matrix<double, 2, 3> r12 = svd.matrixU() * svd.matrixV().leftCols<2>().transpose();
  pose.R.row(0) = r12.row(0);
  pose.R.row(1) = r12.row(1);
  pose.R.row(2) = r12.row(0).cross(r12.row(1));
  pose.t = P.col(3);
  return pose;
}

}  // namespace

Pose fit_pose(const Eigen::Matrix3Xd& X, const Eigen::Matrix2Xd& p, const Eigen::VectorXd& point_weights,
              const Pose* init) {
  const Eigen::Index n = X.cols();
  if (n < 4 || p.cols() != n) throw Error("fit_pose", "needs at least 4 point pairs, got " + std::to_string(n));
  const Eigen::VectorXd w = point_weights.size() == n ? point_weights : Eigen::VectorXd::Ones(n);
  Pose pose = init ? *init : pose_from_affine(X, p, w);

  // Gauss–Newton on (δθ, δs, δt) with R ← exp([δθ]×) R; a little damping keeps
  // near-degenerate marker sets (all on one plane) from jumping.
  double lambda = 1e-6;
  for (int it = 0; it < 20; ++it) {
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    double cost = 0;
    for (Eigen::Index k = 0; k < n; ++k) {
      const Eigen::Vector3d Y = pose.R * X.col(k);
      const Eigen::Vector2d r = pose.s * Y.head<2>() + pose.t - p.col(k);
      Eigen::Matrix<double, 2, 6> J;
      J.leftCols<3>() = -pose.s * skew(Y).topRows<2>();
      J.col(3) = Y.head<2>();
      J.rightCols<2>().setIdentity();
      H += w(k) * J.transpose() * J;
      g += w(k) * J.transpose() * r;
      cost += w(k) * r.squaredNorm();
    }
    H.diagonal().array() += lambda * (1.0 + H.diagonal().array());
    const Eigen::Matrix<double, 6, 1> d = -H.ldlt().solve(g);
    Pose next = pose;
    const Eigen::Vector3d dtheta = d.head<3>();
    if (dtheta.norm() > 0) next.R = Eigen::AngleAxisd(dtheta.norm(), dtheta.normalized()).toRotationMatrix() * pose.R;
    next.s = pose.s + d(3);
    next.t = pose.t + d.tail<2>();
    double next_cost = 0;
    for (Eigen::Index k = 0; k < n; ++k)
      next_cost += w(k) * (next.s * (next.R * X.col(k)).head<2>() + next.t - p.col(k)).squaredNorm();
    if (next_cost < cost) {
      pose = next;
      lambda = std::max(lambda * 0.3, 1e-9);
      if (cost - next_cost < 1e-12 * (1 + cost)) break;
    } else {
      lambda *= 10;
      if (lambda > 1e6) break;
    }
  }
  return pose;
}

AttributeSystem& AttributeSystem::operator+=(const AttributeSystem& o) {
  if (ata.size() == 0) {
    ata = o.ata;
    atg = o.atg;
  } else if (o.ata.size() != 0) {
    ata += o.ata;
    atg += o.atg;
  }
  weight_sum += o.weight_sum;
  return *this;
}

AttributeSystem attribute_system_2d(const FaceModel& model, Attribute a, const Weights& w, const Pose& pose,
                                    const std::vector<int32_t>& vertices, const Eigen::Matrix2Xd& markers,
                                    const Eigen::VectorXd& marker_weights) {
  const Eigen::Index n = static_cast<Eigen::Index>(vertices.size());
  if (markers.cols() != n)
    throw Error("attribute_system_2d", std::to_string(markers.cols()) + " markers for " + std::to_string(n) + " vertices");
  if (marker_weights.size() != 0 && marker_weights.size() != n)
    throw Error("attribute_system_2d", std::to_string(marker_weights.size()) + " weights for " + std::to_string(n) + " markers");
  const Eigen::MatrixXf A = model.attribute_matrix(a, w, vertices);
  // Image rows of the model: B = s · P R A (per vertex), y = markers − t.
  const Eigen::Matrix<float, 2, 3> sPR = (pose.s * pose.R.topRows<2>()).cast<float>();
  Eigen::MatrixXf B(2 * n, A.cols());
  Eigen::VectorXf y(2 * n);
  AttributeSystem sys;
  for (Eigen::Index k = 0; k < n; ++k) {
    const float wk = marker_weights.size() ? static_cast<float>(std::sqrt(std::max(0.0, marker_weights[k]))) : 1.0f;
    B.middleRows<2>(2 * k) = wk * (sPR * A.middleRows<3>(3 * k));
    y.segment<2>(2 * k) = wk * (markers.col(k) - pose.t).cast<float>();
    sys.weight_sum += static_cast<double>(wk) * wk;
  }
  sys.ata = B.transpose() * B;
  sys.atg = B.transpose() * y;
  return sys;
}

Eigen::VectorXf solve_attribute(const FaceModel& model, Attribute a, const AttributeSystem& system, float ridge,
                                const Eigen::VectorXf* prior, float prior_weight) {
  if (system.ata.size() == 0 || !(system.ata.trace() > 0)) return prior ? *prior : model.mean_weights(a);
  return ridge_solve_for_fit(system.ata, system.atg, model.mean_weights(a), ridge, prior, prior_weight);
}

Eigen::VectorXf fit_attribute_2d(const FaceModel& model, Attribute a, const Weights& w, const Pose& pose,
                                 const std::vector<int32_t>& vertices, const Eigen::Matrix2Xd& markers,
                                 float ridge) {
  if (markers.cols() != static_cast<Eigen::Index>(vertices.size()))
    throw Error("fit_attribute_2d", std::to_string(markers.cols()) + " markers for " +
                                        std::to_string(vertices.size()) + " vertices");
  const AttributeSystem sys = attribute_system_2d(model, a, w, pose, vertices, markers);
  return ridge_solve_for_fit(sys.ata, sys.atg, model.mean_weights(a), ridge);
}

MarkerFit fit_markers(const FaceModel& model, const std::vector<int32_t>& vertices, const Eigen::Matrix2Xd& markers,
                      const MarkerFitOptions& options, const Weights* start) {
  MarkerFit fit;
  fit.weights = start ? *start : model.mean();
  auto points = [&] {
    const Eigen::VectorXf f = model.face(fit.weights, vertices);
    return Eigen::Map<const Eigen::Matrix3Xf>(f.data(), 3, static_cast<Eigen::Index>(vertices.size())).cast<double>().eval();
  };
  bool have_pose = false;
  for (int round = 0; round < std::max(1, options.rounds); ++round) {
    fit.pose = fit_pose(points(), markers, {}, have_pose ? &fit.pose : nullptr);
    have_pose = true;
    if (options.fit_identity)
      fit.weights.id = fit_attribute_2d(model, Attribute::Identity, fit.weights, fit.pose, vertices, markers, options.ridge);
    fit.weights.expr =
        fit_attribute_2d(model, Attribute::Expression, fit.weights, fit.pose, vertices, markers, options.ridge);
    fit.weights.vis = fit_attribute_2d(model, Attribute::Viseme, fit.weights, fit.pose, vertices, markers, options.ridge);
  }
  fit.pose = fit_pose(points(), markers, {}, &fit.pose);
  const Eigen::Matrix2Xd proj = project(fit.pose, model.face(fit.weights), vertices);
  fit.rms_px = std::sqrt((proj - markers).colwise().squaredNorm().mean());
  return fit;
}

}  // namespace facebooth
