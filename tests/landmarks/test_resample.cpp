// CropView (pipeline/landmarks/resample.h) against cv::warpAffine itself.
#include <catch2/catch.hpp>

#include <random>

#include <opencv2/imgproc.hpp>

#include "pipeline/landmarks/resample.h"

using facebooth::landmarks_detail::CropView;

namespace {

cv::Mat by_warp_affine(const cv::Mat& gray, cv::Point2d origin, double k, cv::Size size) {
  const cv::Matx23d m(k, 0, -k * origin.x, 0, k, -k * origin.y);
  cv::Mat crop;
  cv::warpAffine(gray, crop, m, size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  return crop;
}

// The view read at every crop pixel, and a ring of pixels off it (0).
cv::Mat read_all(const CropView& v, int& off_nonzero) {
  cv::Mat out(v.size(), CV_8UC1);
  off_nonzero = 0;
  for (int y = -2; y < v.size().height + 2; ++y)
    for (int x = -2; x < v.size().width + 2; ++x) {
      const uint8_t p = v.at(x, y);
      if (x >= 0 && y >= 0 && x < v.size().width && y < v.size().height) out.at<uint8_t>(y, x) = p;
      else off_nonzero += p != 0;
    }
  return out;
}

cv::Mat resample_crop(const cv::Mat& gray, cv::Point2d origin, double k, cv::Size size, bool& on_demand) {
  const CropView v(gray, origin, k, size);
  on_demand = v.on_demand();
  int off = 0;
  cv::Mat out = read_all(v, off);
  CHECK(off == 0);
  return out;
}

}  // namespace

TEST_CASE("CropView gives warpAffine's bytes for the predictor's crops, inside and across the image edges") {
  std::mt19937 rng(11);
  cv::Mat gray(480, 640, CV_8UC1);
  cv::randu(gray, 0, 256);  // noise: every tap and weight shows
  std::uniform_int_distribution<int> ox(-260, 620), oy(-220, 460), side(1, 180);
  int crops = 0, pixels = 0, edge_crops = 0;
  for (const double k : {1.0, 2.0, 4.0})
    for (const cv::Point2d shift : {cv::Point2d(0, 0), cv::Point2d(0.5, 0), cv::Point2d(0, 0.5), cv::Point2d(0.5, 0.5)})
      for (int n = 0; n < 40; ++n) {
        const cv::Point2d origin(ox(rng) + shift.x, oy(rng) + shift.y);
        const cv::Size size(static_cast<int>(side(rng) * k), static_cast<int>(side(rng) * k));
        bool on_demand = false;
        const cv::Mat mine = resample_crop(gray, origin, k, size, on_demand), theirs = by_warp_affine(gray, origin, k, size);
        CHECK(on_demand);
        REQUIRE(mine.size() == size);
        REQUIRE(mine.type() == CV_8UC1);
        const int differ = cv::countNonZero(mine != theirs);
        INFO("k " << k << " origin " << origin << " size " << size);
        CHECK(differ == 0);
        ++crops;
        pixels += size.area();
        const cv::Rect2d reach(origin.x, origin.y, size.width / k, size.height / k);
        if (!(reach.x >= 0 && reach.y >= 0 && reach.br().x < gray.cols - 1 && reach.br().y < gray.rows - 1)) ++edge_crops;
      }
  CHECK(crops == 480);
  CHECK(edge_crops > 100);  // the zero border is exercised, not only the inside
  CHECK(pixels > 3'000'000);
}

TEST_CASE("CropView hands positions off the quarter pixel to warpAffine, with the same result") {
  cv::Mat gray(60, 80, CV_8UC1);
  cv::randu(gray, 0, 256);
  bool on_demand = true;
  const cv::Point2d origin(10.3, 7.125);  // 0.3 is no quarter
  const cv::Mat mine = resample_crop(gray, origin, 2, {50, 40}, on_demand), theirs = by_warp_affine(gray, origin, 2, {50, 40});
  CHECK_FALSE(on_demand);
  CHECK(cv::countNonZero(mine != theirs) == 0);
  const cv::Mat three = resample_crop(gray, {3, 4}, 3, {30, 30}, on_demand);  // k = 3: warpAffine too
  CHECK_FALSE(on_demand);
  CHECK(cv::countNonZero(three != by_warp_affine(gray, {3, 4}, 3, {30, 30})) == 0);
}
