// Kept alignments (stages.h): the first alignment's drawn pixels as runs,
// for the blend pass to restore instead of aligning again.
#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "pipeline/replay/stages.h"

namespace facebooth {

KeptAligned keep_aligned(const AlignedFrame& a) {
  const cv::Rect in_box = a.box & cv::Rect(0, 0, a.coverage.cols, a.coverage.rows);
  KeptAligned k;
  if (in_box.area() == 0) return k;
  const cv::Rect drawn = cv::boundingRect(a.coverage(in_box));
  if (drawn.area() == 0) return k;
  k.box = drawn + in_box.tl();
  size_t count = 0;  // sized exactly first: the vectors are kept, many at once
  size_t run_count = 0;
  for (int y = 0; y < k.box.height; ++y) {
    const uint8_t* c = a.coverage.ptr<uint8_t>(k.box.y + y) + k.box.x;
    for (int x = 0; x < k.box.width; ++x) {
      count += c[x] != 0;
      run_count += c[x] != 0 && (x == 0 || c[x - 1] == 0);
    }
  }
  k.runs.reserve(run_count);
  k.pixels.reserve(count);
  for (int y = 0; y < k.box.height; ++y) {
    const uint8_t* c = a.coverage.ptr<uint8_t>(k.box.y + y) + k.box.x;
    const cv::Vec3b* p = a.image.ptr<cv::Vec3b>(k.box.y + y) + k.box.x;
    for (int x = 0; x < k.box.width;) {
      if (!c[x]) {
        ++x;
        continue;
      }
      const int x0 = x;
      while (x < k.box.width && c[x]) k.pixels.push_back(p[x++]);
      k.runs.push_back({y, x0, x - x0});
    }
  }
  return k;
}

size_t KeptAligned::bytes() const { return runs.capacity() * sizeof(runs[0]) + pixels.capacity() * sizeof(cv::Vec3b); }

AlignedFrame restore_aligned(const KeptAligned& k, cv::Size size, const Eigen::Matrix2Xf& xy,
                             const std::vector<uint8_t>& visible) {
  AlignedFrame a;
  a.image = cv::Mat::zeros(size, CV_8UC3);
  a.coverage = cv::Mat::zeros(size, CV_8U);
  size_t at = 0;
  for (const auto& [y, x0, n] : k.runs) {
    std::copy_n(k.pixels.begin() + static_cast<std::ptrdiff_t>(at), n, a.image.ptr<cv::Vec3b>(k.box.y + y) + k.box.x + x0);
    std::fill_n(a.coverage.ptr<uint8_t>(k.box.y + y) + k.box.x + x0, n, uint8_t{255});
    at += static_cast<size_t>(n);
  }
  a.box = k.box;
  a.target_xy = xy;
  a.visible = visible;
  return a;
}

}  // namespace facebooth
