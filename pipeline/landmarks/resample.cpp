// The predictor's crop, read on demand (resample.h): bilinear on quarter pixels, as warpAffine computes it.
#include "pipeline/landmarks/resample.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace facebooth::landmarks_detail {

namespace {

bool on_half_pixel(double v) {
  const double h = v * 2;
  return std::isfinite(h) && h == std::floor(h) && std::abs(h) < (1 << 28);
}

}  // namespace

CropView::CropView(const cv::Mat& gray, cv::Point2d origin, double k, cv::Size size)
    : gray_(gray), origin_(origin), k_(k), size_(size) {
  const bool quarters = gray.type() == CV_8UC1 && (k == 1 || k == 2 || k == 4) && on_half_pixel(origin.x) &&
                        on_half_pixel(origin.y) && size.width < (1 << 20) && size.height < (1 << 20);
  if (!quarters && size.width > 0 && size.height > 0) {
    const cv::Matx23d m(k, 0, -k * origin.x, 0, k, -k * origin.y);
    cv::warpAffine(gray, made_, m, size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  }
}

uint8_t CropView::sample(long x, long y) const {
  // origin + X/k is exact in binary (k a power of two, origin on a half
  // pixel): a whole pixel and a remainder of 0..3 quarters, exactly.
  const double px = origin_.x + static_cast<double>(x) / k_, py = origin_.y + static_cast<double>(y) / k_;
  const double fx = std::floor(px), fy = std::floor(py);
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  const int qx = static_cast<int>((px - fx) * 4), qy = static_cast<int>((py - fy) * 4);
  const int top = (4 - qx) * gray_at(x0, y0) + (qx ? qx * gray_at(x0 + 1, y0) : 0);
  const int bottom = qy ? (4 - qx) * gray_at(x0, y0 + 1) + (qx ? qx * gray_at(x0 + 1, y0 + 1) : 0) : 0;
  return static_cast<uint8_t>(((4 - qy) * top + qy * bottom + 8) >> 4);
}

}  // namespace facebooth::landmarks_detail
