// Helpers shared by the blend tests: the default model, a projected mesh, the
// brute-force MVC twin and an obvious bilinear sampler.
#pragma once

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/blend/blend.h"
#include "pipeline/model/model.h"

namespace fbblend {

using Poly = std::vector<Eigen::Vector2d>;

inline double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }
inline double area2(const Poly& p) {
  double a = 0;
  for (size_t i = 0; i < p.size(); ++i) a += cross(p[i], p[(i + 1) % p.size()]);
  return a;
}

// The twin: w_k = (tan(α_{k−1}/2) + tan(α_k/2)) / ‖p_k − x‖ (NOTES.md) with
// α_k = atan2 of the signed angle, every loop traversed with the region on its
// left (outer counter-clockwise, holes clockwise), reversing it when needed.
inline Eigen::VectorXd twin_mvc(const Eigen::Vector2d& x, const std::vector<Poly>& loops) {
  std::vector<double> w;
  for (size_t l = 0; l < loops.size(); ++l) {
    Poly p = loops[l];
    const bool reversed = (area2(p) > 0) != (l == 0);
    if (reversed) std::reverse(p.begin(), p.end());
    const size_t m = p.size();
    std::vector<double> alpha(m), wl(m);
    for (size_t i = 0; i < m; ++i) {
      const Eigen::Vector2d a = p[i] - x, b = p[(i + 1) % m] - x;
      alpha[i] = std::atan2(cross(a, b), a.dot(b));
    }
    for (size_t i = 0; i < m; ++i)
      wl[i] = (std::tan(alpha[(i + m - 1) % m] / 2) + std::tan(alpha[i] / 2)) / (p[i] - x).norm();
    if (reversed) std::reverse(wl.begin(), wl.end());
    w.insert(w.end(), wl.begin(), wl.end());
  }
  Eigen::VectorXd v = Eigen::Map<Eigen::VectorXd>(w.data(), static_cast<Eigen::Index>(w.size()));
  return v / v.sum();
}

inline Eigen::Vector3d bilinear(const cv::Mat& img, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double fx = x - x0, fy = y - y0;
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  for (int dy = 0; dy <= 1; ++dy)
    for (int dx = 0; dx <= 1; ++dx) {
      const cv::Vec3b p = img.at<cv::Vec3b>(std::clamp(y0 + dy, 0, img.rows - 1), std::clamp(x0 + dx, 0, img.cols - 1));
      const double wgt = (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy);
      out += wgt * Eigen::Vector3d(p[0], p[1], p[2]);
    }
  return out;
}

inline const facebooth::FaceModel& default_model() {
  static const facebooth::FaceModel m = facebooth::FaceModel::load(facebooth::FaceModel::default_path());
  return m;
}

// The mean face, frontal, its height 60 % of the frame's, centred.
inline Eigen::Matrix2Xf frontal_mesh(const facebooth::FaceModel& m, cv::Size size) {
  const Eigen::VectorXf f = m.face(m.mean());
  std::vector<int32_t> all(static_cast<size_t>(m.vertex_count()));
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int32_t>(i);
  const Eigen::Matrix2Xd unit = facebooth::project(facebooth::Pose::frontal(1, Eigen::Vector2d::Zero()), f, all);
  const Eigen::Vector2d lo = unit.rowwise().minCoeff(), hi = unit.rowwise().maxCoeff();
  const double s = 0.6 * size.height / (hi.y() - lo.y());
  const Eigen::Vector2d t = Eigen::Vector2d(size.width / 2.0, size.height / 2.0) - s * 0.5 * (lo + hi);
  return facebooth::project(facebooth::Pose::frontal(s, t), f, all).cast<float>();
}

}  // namespace fbblend
