// Internal to fb_landmarks: the predictor's crop, resampled without cv::warpAffine.
//
// Contract: resample_crop(gray, origin, k, size) returns the size.width ×
// size.height 8-bit image crop(X, Y) = gray(origin + (X, Y) / k) sampled
// bilinearly with 0 outside `gray`: the same bytes as
//   cv::warpAffine(gray, crop, [k 0 -k·ox; 0 k -k·oy], size, INTER_LINEAR, BORDER_CONSTANT, 0)
// whenever every sample position falls on a quarter pixel (k ∈ {1, 2, 4}
// with origin on a half pixel: what fit() asks for). OpenCV's bilinear
// weights are 1/32 steps in 15-bit fixed point; on quarter pixels they are
// exact, and its rounding is (Σ w·p + 2^14) >> 15, reproduced here as
// (Σ 4wy·4wx·p + 8) >> 4. Anything else (and an 8-bit gray image is required)
// is handed to warpAffine itself, so the result is always warpAffine's.
// Cost: ~1 ns a crop pixel on one thread (no thread pool); warpAffine spent
// ~7 ms a frame here (a 2x crop of a 640×480 face is ~0.65 Mpixel), the
// predictor itself ~6 ms (issue 13).
#pragma once

#include <opencv2/core.hpp>

namespace facebooth::landmarks_detail {

cv::Mat resample_crop(const cv::Mat& gray, cv::Point2d origin, double k, cv::Size size);

}  // namespace facebooth::landmarks_detail
