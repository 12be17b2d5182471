// A per-vertex field (K values) rasterised barycentrically across triangles:
// the blend stage's membrane and the colour stage's gain field.
#include <algorithm>
#include <cmath>

#include "pipeline/align/align.h"
#include "pipeline/common/error.h"

namespace facebooth {

MeshField interpolate_on_mesh(const std::vector<std::array<int32_t, 3>>& triangles, const Eigen::Matrix2Xf& xy,
                              const std::vector<cv::Vec3f>& values, cv::Size size) {
  if (values.size() != static_cast<size_t>(xy.cols()))
    throw Error("mesh field", std::to_string(values.size()) + " values for " + std::to_string(xy.cols()) + " vertices");
  MeshField out;
  const int w = size.width, h = size.height;
  auto pos = [&](int32_t v) { return Eigen::Vector2d(xy(0, v), xy(1, v)); };
  // The pixel centres a triangle's bounding box holds, clipped to the frame (empty when none).
  auto pixels = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
    const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), c.x()}))));
    const int x1 = std::min(w - 1, static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}))));
    const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({a.y(), b.y(), c.y()}))));
    const int y1 = std::min(h - 1, static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}))));
    return x0 > x1 || y0 > y1 ? cv::Rect() : cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
  };
  auto area2 = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
    return (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
  };
  for (const auto& t : triangles) {
    for (int32_t v : t)
      if (v < 0 || v >= xy.cols()) throw Error("mesh field", "triangle vertex " + std::to_string(v) + " out of range");
    const Eigen::Vector2d a = pos(t[0]), b = pos(t[1]), c = pos(t[2]);
    if (std::abs(area2(a, b, c)) < 1e-12) continue;
    out.box |= pixels(a, b, c);
  }
  out.values = cv::Mat::zeros(out.box.size(), CV_32FC3);
  out.drawn = cv::Mat::zeros(out.box.size(), CV_8U);
  if (out.box.empty()) return out;
  // The face's own winding is the one most of its area has. Triangles turned
  // the other way (the far side of a turned head, a fold where a cheek
  // creases) are drawn first, so where they overlap the front the front's
  // values show: drawn last-over, a fold put the value of vertices far apart
  // on the surface side by side, a step in the field.
  double winding = 0;
  for (const auto& t : triangles) winding += area2(pos(t[0]), pos(t[1]), pos(t[2]));
  for (int pass = 0; pass < 2; ++pass)
  for (const auto& t : triangles) {
    const Eigen::Vector2d a = pos(t[0]), b = pos(t[1]), c = pos(t[2]);
    const double area = area2(a, b, c);
    if (std::abs(area) < 1e-12) continue;
    if ((area * winding > 0) != (pass == 1)) continue;
    const cv::Rect r = pixels(a, b, c);
    if (r.empty()) continue;
    const int x0 = r.x, x1 = r.x + r.width - 1, y0 = r.y, y1 = r.y + r.height - 1;
    const cv::Vec3f ra = values[static_cast<size_t>(t[0])], rb = values[static_cast<size_t>(t[1])],
                    rc = values[static_cast<size_t>(t[2])];
    // Barycentric λ_i(x, y) = α_i(y) + β_i x; per row, the span where all three
    // are ≥ kEdge, so the inner loop only writes.
    const double beta[3] = {(b.y() - c.y()) / area, (c.y() - a.y()) / area, (a.y() - b.y()) / area};
    constexpr double kEdge = -1e-7;  // shared edges are covered by both triangles (same values there)
    for (int y = y0; y <= y1; ++y) {
      const double alpha[3] = {(b.x() * (c.y() - y) - (b.y() - y) * c.x()) / area,
                               (c.x() * (a.y() - y) - (c.y() - y) * a.x()) / area,
                               (a.x() * (b.y() - y) - (a.y() - y) * b.x()) / area};
      double lo = x0, hi = x1;
      for (int i = 0; i < 3; ++i) {
        if (beta[i] > 0) lo = std::max(lo, (kEdge - alpha[i]) / beta[i]);
        else if (beta[i] < 0) hi = std::min(hi, (kEdge - alpha[i]) / beta[i]);
        else if (alpha[i] < kEdge) hi = lo - 1;
      }
      const int xs = static_cast<int>(std::ceil(lo)), xe = static_cast<int>(std::floor(hi));
      auto* m = out.values.ptr<cv::Vec3f>(y - out.box.y);  // index x − box.x
      auto* g = out.drawn.ptr<uint8_t>(y - out.box.y);
      for (int x = xs; x <= xe; ++x) {
        const float l0 = static_cast<float>(alpha[0] + beta[0] * x), l1 = static_cast<float>(alpha[1] + beta[1] * x);
        const float l2 = static_cast<float>(alpha[2] + beta[2] * x);
        m[x - out.box.x] = l0 * ra + l1 * rb + l2 * rc;
        g[x - out.box.x] = 255;
      }
    }
  }
  return out;
}

}  // namespace facebooth
