// Internal to fb_landmarks: the predictor's crop, read pixel by pixel without making it.
//
// Contract: CropView(gray, origin, k, size) stands for the size.width ×
// size.height 8-bit image crop(X, Y) = gray(origin + (X, Y) / k), sampled
// bilinearly with 0 outside `gray`, byte for byte what
//   cv::warpAffine(gray, crop, [k 0 -k·ox; 0 k -k·oy], size, INTER_LINEAR, BORDER_CONSTANT, 0)
// makes. at(X, Y) reads one crop pixel (0 off the crop, as dlib reads off an
// image). Where every sample falls on a quarter pixel (k ∈ {1, 2, 4}, origin
// on a half pixel: what fit() asks for) it is computed on demand: OpenCV's
// bilinear weights are 1/32 steps in 15-bit fixed point, exact on quarter
// pixels, and its rounding (Σ w·p + 2^14) >> 15 is (Σ 4wy·4wx·p + 8) >> 4 here.
// Otherwise (or for a non-8-bit-gray image) the view makes the crop with
// warpAffine itself and reads that, so at() is always warpAffine's byte.
// Cost: ~10 ns a pixel read; nothing up front on quarter pixels. The 68-point
// predictor reads ~6000 pixels a fit where a 2x crop of a 640×480 face is
// ~0.65 Mpixel (warpAffine takes ~7 ms a frame to make it).
#pragma once

#include <cstdint>

#include <opencv2/core.hpp>

namespace facebooth::landmarks_detail {

class CropView {
 public:
  CropView(const cv::Mat& gray, cv::Point2d origin, double k, cv::Size size);
  cv::Size size() const { return size_; }
  bool on_demand() const { return made_.empty(); }  // false: the crop was made by warpAffine
  uint8_t at(long x, long y) const {
    if (x < 0 || y < 0 || x >= size_.width || y >= size_.height) return 0;
    if (!made_.empty()) return made_.at<uint8_t>(static_cast<int>(y), static_cast<int>(x));
    return sample(x, y);
  }

 private:
  uint8_t sample(long x, long y) const;
  uint8_t gray_at(int x, int y) const {
    return x < 0 || y < 0 || x >= gray_.cols || y >= gray_.rows ? 0 : gray_.ptr<uint8_t>(y)[x];
  }

  cv::Mat gray_, made_;
  cv::Point2d origin_;
  double k_ = 1;
  cv::Size size_;
};

}  // namespace facebooth::landmarks_detail
