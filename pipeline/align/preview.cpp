// Pixels of a masked aligned face, and the preview people look at (no blending).
#include <opencv2/imgproc.hpp>

#include "pipeline/align/align.h"
#include "pipeline/align/raster.h"
#include "pipeline/common/error.h"

namespace facebooth {

namespace {

cv::Point2f pt(const AlignedFrame& a, int32_t v) { return {a.target_xy(0, v), a.target_xy(1, v)}; }

void check(const AlignedFrame& a, const Topology& topo, const std::vector<uint8_t>& mask) {
  if (a.image.empty() || a.coverage.size() != a.image.size()) throw Error("preview", "aligned frame is empty");
  const auto k = static_cast<size_t>(a.target_xy.cols());
  if (mask.size() != k || a.visible.size() != k)
    throw Error("preview", "mask has " + std::to_string(mask.size()) + " vertices, the aligned face " + std::to_string(k));
  for (const auto& t : topo.triangles)
    for (int32_t v : t)
      if (v < 0 || static_cast<size_t>(v) >= k) throw Error("preview", "topology does not match the aligned face");
}

}  // namespace

cv::Mat mask_pixels(const AlignedFrame& a, const Topology& topo, const std::vector<uint8_t>& mask) {
  check(a, topo, mask);
  // Sub-pixel vertex positions (4 fractional bits) so the fill matches the rasteriser's triangles.
  constexpr int kShift = 4;
  cv::Mat tri_mask = cv::Mat::zeros(a.coverage.size(), CV_8U);
  for (const auto& t : topo.triangles) {
    if (!mask[static_cast<size_t>(t[0])] || !mask[static_cast<size_t>(t[1])] || !mask[static_cast<size_t>(t[2])]) continue;
    cv::Point p[3];
    for (int i = 0; i < 3; ++i) {
      const cv::Point2f q = pt(a, t[i]) * static_cast<float>(1 << kShift);
      p[i] = cv::Point(cvRound(q.x), cvRound(q.y));
    }
    cv::fillConvexPoly(tri_mask, p, 3, cv::Scalar(255), cv::LINE_8, kShift);
  }
  return tri_mask & a.coverage;
}

cv::Mat preview_frame(const cv::Mat& target, const AlignedFrame& a, const Topology& topo,
                      const std::vector<uint8_t>& mask, bool wireframe) {
  check(a, topo, mask);
  if (target.size() != a.image.size() || target.type() != CV_8UC3)
    throw Error("preview", "target frame is not BGR of the aligned frame's size");
  cv::Mat out = target.clone();
  a.image.copyTo(out, mask_pixels(a, topo, mask));
  if (!wireframe) return out;
  auto line = [&](int32_t u, int32_t v, const cv::Scalar& colour) {
    cv::line(out, pt(a, u), pt(a, v), colour, 1, cv::LINE_AA);
  };
  for (const auto& t : topo.triangles) {
    bool draw = true;
    for (int32_t v : t) draw = draw && mask[static_cast<size_t>(v)] && a.visible[static_cast<size_t>(v)];
    const Eigen::Vector3f p0(a.target_xy(0, t[0]), a.target_xy(1, t[0]), 0);
    const Eigen::Vector3f p1(a.target_xy(0, t[1]), a.target_xy(1, t[1]), 0);
    const Eigen::Vector3f p2(a.target_xy(0, t[2]), a.target_xy(1, t[2]), 0);
    if (!draw || !raster::front_facing(p0, p1, p2)) continue;
    for (int i = 0; i < 3; ++i) line(t[i], t[(i + 1) % 3], cv::Scalar(0, 200, 0));
  }
  // The boundary loops, closing each loop where the next vertex is no mesh edge away.
  const std::vector<int32_t> b = mask_boundary(topo, mask);
  size_t start = 0;
  for (size_t i = 0; i < b.size(); ++i) {
    const bool last = i + 1 == b.size();
    bool adjacent = false;
    if (!last)
      for (const auto& t : topo.triangles)
        for (int j = 0; j < 3 && !adjacent; ++j) adjacent = t[j] == b[i] && t[(j + 1) % 3] == b[i + 1];
    if (adjacent) {
      line(b[i], b[i + 1], cv::Scalar(0, 230, 255));
    } else {
      line(b[i], b[start], cv::Scalar(0, 230, 255));
      start = i + 1;
    }
  }
  return out;
}

}  // namespace facebooth
