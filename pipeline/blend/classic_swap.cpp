// Comparator (c) (`--method classic`): the classic image-space face swap — a
// piecewise-affine warp on the Delaunay triangles of the 68 landmarks, then
// Poisson cloning (Pérez et al. 2003, cv::seamlessClone) inside the hull.
#include <algorithm>
#include <limits>

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"

namespace facebooth {
namespace {

using Points = std::array<cv::Point2f, 68>;

// Delaunay triangles of the points as index triples (cv::Subdiv2D gives
// coordinates; they are matched back to the points they were made from).
std::vector<std::array<int, 3>> delaunay(const Points& pts) {
  cv::Rect2f bounds = cv::boundingRect(std::vector<cv::Point2f>(pts.begin(), pts.end()));
  const cv::Rect rect(static_cast<int>(std::floor(bounds.x)) - 10, static_cast<int>(std::floor(bounds.y)) - 10,
                      static_cast<int>(std::ceil(bounds.width)) + 21, static_cast<int>(std::ceil(bounds.height)) + 21);
  cv::Subdiv2D subdiv(rect);
  for (const auto& p : pts) subdiv.insert(p);
  std::vector<cv::Vec6f> list;
  subdiv.getTriangleList(list);
  auto index_of = [&](float x, float y) {
    int best = -1;
    float best_d = 1e-3f;
    for (int i = 0; i < 68; ++i) {
      const float d = std::abs(pts[static_cast<size_t>(i)].x - x) + std::abs(pts[static_cast<size_t>(i)].y - y);
      if (d < best_d) best_d = d, best = i;
    }
    return best;  // -1: one of Subdiv2D's virtual outer vertices
  };
  std::vector<std::array<int, 3>> tris;
  for (const auto& t : list) {
    const std::array<int, 3> idx = {index_of(t[0], t[1]), index_of(t[2], t[3]), index_of(t[4], t[5])};
    if (idx[0] >= 0 && idx[1] >= 0 && idx[2] >= 0) tris.push_back(idx);
  }
  return tris;
}

// The smallest n ≥ len whose DST length 2(n − 1) is a product of 2, 3 and 5.
int dft_friendly(int len) {
  int n = std::max(len, 3);
  while (cv::getOptimalDFTSize(2 * (n - 1)) != 2 * (n - 1)) ++n;
  return n;
}

// `box` grown (about its centre, then shifted to fit) to DFT-friendly sides
// inside `frame`; per side, the original where the grown one cannot fit.
cv::Rect padded_box(const cv::Rect& box, const cv::Rect& frame) {
  auto side = [](int pos, int len, int lo, int hi) {  // [lo, hi) the allowed range
    const int n = dft_friendly(len);
    if (n > hi - lo) return std::pair{pos, len};
    const int start = std::clamp(pos - (n - len) / 2, lo, hi - n);
    return std::pair{start, n};
  };
  const auto [x, w] = side(box.x, box.width, frame.x, frame.x + frame.width);
  const auto [y, h] = side(box.y, box.height, frame.y, frame.y + frame.height);
  return {x, y, w, h};
}

void check_image(const cv::Mat& m, const char* what) {
  if (m.empty() || m.type() != CV_8UC3) throw Error("classic swap", std::string(what) + " is not an 8-bit BGR image");
}

}  // namespace

cv::Mat landmark_hull_mask(cv::Size size, const Points& landmarks) {
  std::vector<cv::Point> pts;
  for (const auto& p : landmarks) pts.emplace_back(cvRound(p.x), cvRound(p.y));
  std::vector<cv::Point> hull;
  cv::convexHull(pts, hull);
  cv::Mat mask = cv::Mat::zeros(size, CV_8U);
  cv::fillConvexPoly(mask, hull, cv::Scalar(255));
  return mask;
}

cv::Mat classic_swap(const cv::Mat& source, const Points& source_landmarks, const cv::Mat& target,
                     const Points& target_landmarks) {
  check_image(source, "source");
  check_image(target, "target");
  const cv::Rect frame(0, 0, target.cols, target.rows);
  // Uncovered hull pixels (rasterisation rounding) fall back to the target, not black.
  cv::Mat warped = target.clone();
  for (const auto& t : delaunay(target_landmarks)) {
    std::array<cv::Point2f, 3> s, d;
    for (int k = 0; k < 3; ++k)
      s[static_cast<size_t>(k)] = source_landmarks[static_cast<size_t>(t[static_cast<size_t>(k)])],
      d[static_cast<size_t>(k)] = target_landmarks[static_cast<size_t>(t[static_cast<size_t>(k)])];
    const cv::Rect box = cv::boundingRect(std::vector<cv::Point2f>(d.begin(), d.end())) & frame;
    if (box.empty()) continue;
    std::array<cv::Point2f, 3> local;
    for (int k = 0; k < 3; ++k) local[static_cast<size_t>(k)] = d[static_cast<size_t>(k)] - cv::Point2f(box.tl());
    const cv::Mat affine = cv::getAffineTransform(s.data(), local.data());
    cv::Mat patch;
    cv::warpAffine(source, patch, affine, box.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
    cv::Mat tri_mask = cv::Mat::zeros(box.size(), CV_8U);
    constexpr int kShift = 4;  // sub-pixel vertices for fillConvexPoly
    std::array<cv::Point, 3> fixed;
    for (int k = 0; k < 3; ++k)
      fixed[static_cast<size_t>(k)] = cv::Point(cvRound(local[static_cast<size_t>(k)].x * (1 << kShift)),
                                                cvRound(local[static_cast<size_t>(k)].y * (1 << kShift)));
    cv::fillConvexPoly(tri_mask, fixed.data(), 3, cv::Scalar(255), cv::LINE_8, kShift);
    patch.copyTo(warped(box), tri_mask);
  }

  cv::Mat mask = landmark_hull_mask(target.size(), target_landmarks);
  // seamlessClone clears the mask's outer pixel ring and needs the ROI inside the frame.
  const cv::Rect inset(2, 2, std::max(0, target.cols - 4), std::max(0, target.rows - 4));
  cv::Mat keep = cv::Mat::zeros(mask.size(), CV_8U);
  keep(inset).setTo(255);
  mask &= keep;
  if (cv::countNonZero(mask) == 0) return target.clone();
  // OpenCV solves the Poisson equation on the mask's bounding box with DSTs of
  // length 2(n − 1); for a prime factor there the DFT is slow (275×272: 0.4 s,
  // 289×289: 0.06 s). Two mask pixels at the corners of a friendlier box widen
  // the solve domain; the cloner erodes them away and their output is dropped.
  cv::Mat clone_mask = mask.clone();
  const cv::Rect roi = padded_box(cv::boundingRect(mask), inset);
  clone_mask.at<uint8_t>(roi.y, roi.x) = 255;
  clone_mask.at<uint8_t>(roi.y + roi.height - 1, roi.x + roi.width - 1) = 255;
  // seamlessClone puts the mask's bounding box at p − (w/2, h/2): this p maps it onto itself.
  const cv::Point centre(roi.x + roi.width / 2, roi.y + roi.height / 2);
  cv::Mat cloned;
  cv::seamlessClone(warped, target, clone_mask, centre, cloned, cv::NORMAL_CLONE);
  cv::Mat out = target.clone();
  cloned.copyTo(out, mask);
  return out;
}

}  // namespace facebooth
