// PSNR and temporal flicker (issue 6, item 5).
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>

#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"

using namespace facebooth;

TEST_CASE("psnr_inside equals a hand computation") {
  cv::Mat a(2, 3, CV_8UC3, cv::Scalar(100, 100, 100)), b = a.clone();
  b.at<cv::Vec3b>(0, 0) = cv::Vec3b(110, 100, 97);  // squared errors 100 + 0 + 9
  b.at<cv::Vec3b>(1, 2) = cv::Vec3b(0, 0, 0);       // outside the mask
  cv::Mat mask = cv::Mat::zeros(2, 3, CV_8U);
  mask.at<uint8_t>(0, 0) = 255;
  mask.at<uint8_t>(0, 1) = 1;
  // MSE = 109 / (2 pixels × 3 channels)
  const double want = 10 * std::log10(255.0 * 255.0 / (109.0 / 6.0));
  CHECK(psnr_inside(a, b, mask) == Approx(want).epsilon(1e-12));
  CHECK(want == Approx(35.5381).margin(1e-4));
  cv::Mat same_mask = cv::Mat::zeros(2, 3, CV_8U);
  same_mask.at<uint8_t>(0, 1) = 255;
  CHECK(psnr_inside(a, b, same_mask) == std::numeric_limits<double>::infinity());
  CHECK_THROWS_AS(psnr_inside(a, b, cv::Mat::zeros(2, 3, CV_8U)), Error);
  CHECK_THROWS_AS(psnr_inside(a, cv::Mat(2, 2, CV_8UC3), mask), Error);
}

TEST_CASE("temporal_flicker checks its input") {
  const std::vector<cv::Mat> one = {cv::Mat(16, 16, CV_8UC3, cv::Scalar(1, 2, 3))};
  CHECK_THROWS_AS(temporal_flicker(one, one, {}), Error);
  const std::vector<cv::Mat> two = {cv::Mat(16, 16, CV_8UC3, cv::Scalar(1, 2, 3)), cv::Mat(16, 16, CV_8UC3, cv::Scalar(1, 2, 3))};
  CHECK_THROWS_AS(temporal_flicker(two, two, {}), Error);  // a still target: nothing to compare with
  CHECK_THROWS_AS(temporal_flicker(one, two, {}), Error);
}
