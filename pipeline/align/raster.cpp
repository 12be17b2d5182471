// The z-buffer rasteriser (see raster.h): edge functions over each triangle's
// bounding box, clipped to the image.
#include "pipeline/align/raster.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace facebooth::raster {

ZBuffer rasterise(const std::vector<std::array<int32_t, 3>>& triangles, const Eigen::Matrix3Xf& screen, cv::Size size) {
  ZBuffer z;
  z.depth.create(size, CV_32F);
  z.depth.setTo(std::numeric_limits<float>::infinity());
  z.tri.create(size, CV_32S);
  z.tri.setTo(-1);
  z.bary.create(size, CV_32FC2);  // only read where tri ≥ 0
  for (size_t t = 0; t < triangles.size(); ++t) {
    const Eigen::Vector3f a = screen.col(triangles[t][0]), b = screen.col(triangles[t][1]), c = screen.col(triangles[t][2]);
    // Twice the signed area; front-facing triangles have area2 < 0.
    const float area2 = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
    if (!(area2 < -1e-9f)) continue;  // back-facing, degenerate or NaN
    const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), c.x()}))));
    const int x1 = std::min(size.width - 1, static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}))));
    const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({a.y(), b.y(), c.y()}))));
    const int y1 = std::min(size.height - 1, static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}))));
    const float inv = 1.0f / area2;
    for (int y = y0; y <= y1; ++y) {
      float* dp = z.depth.ptr<float>(y);
      int32_t* tp = z.tri.ptr<int32_t>(y);
      cv::Vec2f* bp = z.bary.ptr<cv::Vec2f>(y);
      const float py = static_cast<float>(y);
      for (int x = x0; x <= x1; ++x) {
        const float px = static_cast<float>(x);
        // b1 weighs vertex b: area of (a, p, c) over area of (a, b, c); likewise b2.
        const float b1 = ((px - a.x()) * (c.y() - a.y()) - (py - a.y()) * (c.x() - a.x())) * inv;
        const float b2 = ((b.x() - a.x()) * (py - a.y()) - (b.y() - a.y()) * (px - a.x())) * inv;
        const float b0 = 1.0f - b1 - b2;
        constexpr float kEdge = -1e-5f;  // edges inclusive, so shared edges leave no cracks
        if (b0 < kEdge || b1 < kEdge || b2 < kEdge) continue;
        const float d = b0 * a.z() + b1 * b.z() + b2 * c.z();
        if (d < dp[x]) {
          dp[x] = d;
          tp[x] = static_cast<int32_t>(t);
          bp[x] = cv::Vec2f(b1, b2);
        }
      }
    }
  }
  return z;
}

}  // namespace facebooth::raster
