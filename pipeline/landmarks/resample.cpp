// The predictor's crop (resample.h): bilinear on quarter pixels, as warpAffine computes it.
#include "pipeline/landmarks/resample.h"

#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace facebooth::landmarks_detail {

namespace {

// Position p (pixels) as a whole pixel and a weight in quarters of the next
// one, if p lies on a quarter pixel.
bool quarter(double p, int& whole, int& q) {
  const double f = std::floor(p);
  const double r = (p - f) * 4;
  if (std::abs(r - std::round(r)) > 1e-9) return false;
  whole = static_cast<int>(f);
  q = static_cast<int>(std::round(r));
  if (q == 4) ++whole, q = 0;
  return true;
}

cv::Mat with_warp_affine(const cv::Mat& gray, cv::Point2d origin, double k, cv::Size size) {
  const cv::Matx23d m(k, 0, -k * origin.x, 0, k, -k * origin.y);
  cv::Mat crop;
  cv::warpAffine(gray, crop, m, size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  return crop;
}

}  // namespace

cv::Mat resample_crop(const cv::Mat& gray, cv::Point2d origin, double k, cv::Size size) {
  if (gray.type() != CV_8UC1 || size.width <= 0 || size.height <= 0 || !(k == 1 || k == 2 || k == 4))
    return with_warp_affine(gray, origin, k, size);
  // Per output column and row: the source pixel and the next one's weight (quarters).
  std::vector<int> xs(static_cast<size_t>(size.width)), qx(xs.size()), ys(static_cast<size_t>(size.height)),
      qy(ys.size());
  for (int x = 0; x < size.width; ++x)
    if (!quarter(origin.x + x / k, xs[static_cast<size_t>(x)], qx[static_cast<size_t>(x)]))
      return with_warp_affine(gray, origin, k, size);
  for (int y = 0; y < size.height; ++y)
    if (!quarter(origin.y + y / k, ys[static_cast<size_t>(y)], qy[static_cast<size_t>(y)]))
      return with_warp_affine(gray, origin, k, size);
  // The source pixels the taps reach, 0 outside the image (BORDER_CONSTANT).
  const int x0 = xs.front(), x1 = xs.back() + 1, y0 = ys.front(), y1 = ys.back() + 1;
  cv::Mat src = cv::Mat::zeros(y1 - y0 + 1, x1 - x0 + 1, CV_8UC1);
  const cv::Rect in = cv::Rect(x0, y0, src.cols, src.rows) & cv::Rect(0, 0, gray.cols, gray.rows);
  if (in.area() > 0) gray(in).copyTo(src(in - cv::Point(x0, y0)));
  cv::Mat crop(size, CV_8UC1);
  std::vector<int> row(static_cast<size_t>(size.width) * 2);  // the two source rows, resampled across (× 4)
  auto across = [&](int sy, int* out) {
    const uint8_t* s = src.ptr<uint8_t>(sy - y0);
    for (int x = 0; x < size.width; ++x) {
      const int i = xs[static_cast<size_t>(x)] - x0, q = qx[static_cast<size_t>(x)];
      out[x] = (4 - q) * s[i] + q * s[i + 1];
    }
  };
  int have0 = INT32_MIN, have1 = INT32_MIN;  // the source rows held in row[0..w) and row[w..2w)
  int* r0 = row.data();
  int* r1 = row.data() + size.width;
  for (int y = 0; y < size.height; ++y) {
    const int sy = ys[static_cast<size_t>(y)], q = qy[static_cast<size_t>(y)];
    if (have0 != sy) {
      if (have1 == sy) {
        std::swap(r0, r1);
        std::swap(have0, have1);
      } else {
        across(sy, r0);
        have0 = sy;
      }
    }
    uint8_t* o = crop.ptr<uint8_t>(y);
    if (q == 0) {
      for (int x = 0; x < size.width; ++x) o[x] = static_cast<uint8_t>((4 * r0[x] + 8) >> 4);
    } else {
      if (have1 != sy + 1) {
        across(sy + 1, r1);
        have1 = sy + 1;
      }
      for (int x = 0; x < size.width; ++x) o[x] = static_cast<uint8_t>(((4 - q) * r0[x] + q * r1[x] + 8) >> 4);
    }
  }
  return crop;
}

}  // namespace facebooth::landmarks_detail
