// PSNR, temporal flicker and repeated frames.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>

#include <opencv2/imgproc.hpp>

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

TEST_CASE("repeats_frame: a re-encoded repeat is one, a mouth moving in a still face is not") {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> level(40, 200);
  cv::Mat a(120, 160, CV_8UC3);
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x)
      a.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>(level(rng)), static_cast<uint8_t>(level(rng)),
                                        static_cast<uint8_t>(level(rng)));
  const cv::Rect face(40, 20, 80, 80);
  CHECK(repeats_frame(a, a.clone(), face));
  // A repeat after a lossy codec: a few pixels off by one or two levels (mean 0.03).
  cv::Mat coded = a.clone();
  for (int i = 0; i < 150; ++i) coded.at<cv::Vec3b>(20 + i % 80, 40 + (i * 37) % 80) += cv::Vec3b(2, 2, 2);
  CHECK(repeats_frame(coded, a, face));
  // A mouth opening: a 12 × 6 px patch 40 levels darker inside the face (mean 0.45).
  cv::Mat mouth = a.clone();
  mouth(cv::Rect(74, 80, 12, 6)) -= cv::Scalar(40, 40, 40);
  CHECK_FALSE(repeats_frame(mouth, a, face));
  // The same change outside the box does not count; a box off the frame is no repeat.
  CHECK(repeats_frame(mouth, a, cv::Rect(0, 0, 40, 40)));
  CHECK_FALSE(repeats_frame(a, a, cv::Rect(500, 500, 10, 10)));
  // A brightness step of one level over the whole face is a real change (a light).
  CHECK_FALSE(repeats_frame(a + cv::Scalar(1, 1, 1), a, face));
  // Grey works too; mismatched frames are an Error.
  cv::Mat ga, gm;
  cv::cvtColor(a, ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(mouth, gm, cv::COLOR_BGR2GRAY);
  CHECK_FALSE(repeats_frame(gm, ga, face));
  CHECK_THROWS_AS(repeats_frame(a, ga, face), Error);
  CHECK_THROWS_AS(repeats_frame(a, cv::Mat(60, 80, CV_8UC3), face), Error);
}
