// The z-buffer rasteriser (see raster.h): edge functions over each triangle's
// bounding box, clipped to the image.
#include "pipeline/align/raster.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace facebooth::raster {

ZBuffer rasterise(const std::vector<std::array<int32_t, 3>>& triangles, const Eigen::Matrix3Xf& screen, cv::Size size) {
  // Twice the signed area; front-facing triangles have area2 < 0.
  auto area2 = [](const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c) {
    return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
  };
  // The pixels a triangle may cover: its bounding box's pixel centres, clipped to the image.
  auto pixels = [&](const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c) {
    const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), c.x()}))));
    const int x1 = std::min(size.width - 1, static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}))));
    const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({a.y(), b.y(), c.y()}))));
    const int y1 = std::min(size.height - 1, static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}))));
    return cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);  // empty when x1 < x0 or y1 < y0
  };
  ZBuffer z;
  int bx0 = size.width, by0 = size.height, bx1 = 0, by1 = 0;  // the union, exclusive ends
  for (const auto& t : triangles) {
    const Eigen::Vector3f a = screen.col(t[0]), b = screen.col(t[1]), c = screen.col(t[2]);
    if (!(area2(a, b, c) < -1e-9f)) continue;  // back-facing, degenerate or NaN
    const cv::Rect r = pixels(a, b, c);
    if (r.width <= 0 || r.height <= 0) continue;
    bx0 = std::min(bx0, r.x), by0 = std::min(by0, r.y);
    bx1 = std::max(bx1, r.x + r.width), by1 = std::max(by1, r.y + r.height);
  }
  z.box = bx1 > bx0 && by1 > by0 ? cv::Rect(bx0, by0, bx1 - bx0, by1 - by0) : cv::Rect();
  z.depth.create(z.box.size(), CV_32F);
  z.depth.setTo(std::numeric_limits<float>::infinity());
  z.tri.create(z.box.size(), CV_32S);
  z.tri.setTo(-1);
  z.bary.create(z.box.size(), CV_32FC2);  // only read where tri ≥ 0
  if (z.box.empty()) return z;
  for (size_t t = 0; t < triangles.size(); ++t) {
    const Eigen::Vector3f a = screen.col(triangles[t][0]), b = screen.col(triangles[t][1]), c = screen.col(triangles[t][2]);
    const float a2 = area2(a, b, c);
    if (!(a2 < -1e-9f)) continue;
    const cv::Rect r = pixels(a, b, c);
    const float inv = 1.0f / a2;
    // Per row, the span of x where the triangle can be: each edge function
    // is linear in x, so its sign changes once. The span is padded by a pixel
    // each side and the exact test below still decides every pixel, so only
    // pixels certainly outside are skipped (the same pixels as testing the
    // whole bounding box, half the work).
    const double ax = a.x(), ay = a.y(), bx = b.x(), by = b.y(), cx = c.x(), cy = c.y();
    for (int y = r.y; y < r.y + r.height; ++y) {
      float* dp = z.depth.ptr<float>(y - z.box.y);  // index x − box.x
      int32_t* tp = z.tri.ptr<int32_t>(y - z.box.y);
      cv::Vec2f* bp = z.bary.ptr<cv::Vec2f>(y - z.box.y);
      const float py = static_cast<float>(y);
      double lo = r.x, hi = r.x + r.width - 1;
      // Edge (p, q): e(x) = (q.x − p.x)(y − p.y) − (q.y − p.y)(x − p.x); inside a
      // front-facing (negative-area) triangle every e ≤ 0.
      auto clip = [&](double px_, double py_, double qx, double qy) {
        const double slope = -(qy - py_), at0 = (qx - px_) * (y - py_) + (qy - py_) * px_;  // e(x) = at0 + slope·x
        if (slope > 0) hi = std::min(hi, -at0 / slope + 1);
        else if (slope < 0) lo = std::max(lo, -at0 / slope - 1);
        else if (at0 > 0.5 * std::abs(qx - px_)) hi = lo - 1;  // a horizontal edge, the row over half a pixel outside it
      };
      clip(ax, ay, bx, by);
      clip(bx, by, cx, cy);
      clip(cx, cy, ax, ay);
      const int xs = std::max(r.x, static_cast<int>(std::floor(lo))),
                xe = std::min(r.x + r.width - 1, static_cast<int>(std::ceil(hi)));
      for (int x = xs; x <= xe; ++x) {
        const float px = static_cast<float>(x);
        // b1 weighs vertex b: area of (a, p, c) over area of (a, b, c); likewise b2.
        const float b1 = ((px - a.x()) * (c.y() - a.y()) - (py - a.y()) * (c.x() - a.x())) * inv;
        const float b2 = ((b.x() - a.x()) * (py - a.y()) - (b.y() - a.y()) * (px - a.x())) * inv;
        const float b0 = 1.0f - b1 - b2;
        constexpr float kEdge = -1e-5f;  // edges inclusive, so shared edges leave no cracks
        if (b0 < kEdge || b1 < kEdge || b2 < kEdge) continue;
        const float d = b0 * a.z() + b1 * b.z() + b2 * c.z();
        const int i = x - z.box.x;
        if (d < dp[i]) {
          dp[i] = d;
          tp[i] = static_cast<int32_t>(t);
          bp[i] = cv::Vec2f(b1, b2);
        }
      }
    }
  }
  return z;
}

}  // namespace facebooth::raster
