// LandmarkDetector::fit's own evaluation of dlib's cascade (landmarks.cpp,
// Cascade) against dlib::shape_predictor on the crop the earlier code made
// with warpAffine: the same points, exactly, for every sub-pixel method.
// (This test includes dlib: it is the reference.)
#include <catch2/catch.hpp>

#include <fstream>
#include <random>

#include <dlib/image_processing.h>
#include <dlib/opencv/cv_image.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/landmarks/landmarks.h"
#include "tests/fixtures/fixture_test_util.h"

using namespace facebooth;

namespace {

// dlib's predictor on the crop k·(gray − origin), as fit_on_crop defines it
// (half a box of margin, origin on the floor of the box's corner plus the shift).
std::array<cv::Point2f, kNumLandmarks> reference(const dlib::shape_predictor& sp, const cv::Mat& gray,
                                                 const cv::Rect2f& box, double k, cv::Point2d shift) {
  const double mx = 0.5 * box.width, my = 0.5 * box.height;
  const cv::Point2d origin(std::floor(box.x - mx) + shift.x, std::floor(box.y - my) + shift.y);
  const cv::Size size(static_cast<int>(std::ceil((box.width + 2 * mx + 2) * k)),
                      static_cast<int>(std::ceil((box.height + 2 * my + 2) * k)));
  const cv::Matx23d m(k, 0, -k * origin.x, 0, k, -k * origin.y);
  cv::Mat crop;
  cv::warpAffine(gray, crop, m, size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  const cv::Rect2f cbox(static_cast<float>(k * (box.x - origin.x)), static_cast<float>(k * (box.y - origin.y)),
                        static_cast<float>(k * box.width), static_cast<float>(k * box.height));
  const dlib::rectangle r(std::lround(cbox.x), std::lround(cbox.y), std::lround(cbox.x + cbox.width),
                          std::lround(cbox.y + cbox.height));
  const dlib::full_object_detection det = sp(dlib::cv_image<unsigned char>(crop), r);
  std::array<cv::Point2f, kNumLandmarks> out{};
  for (int i = 0; i < kNumLandmarks; ++i) {
    const dlib::point p = det.part(static_cast<unsigned long>(i));
    out[static_cast<size_t>(i)] = cv::Point2f(static_cast<float>(p.x() / k + origin.x),
                                              static_cast<float>(p.y() / k + origin.y));
  }
  return out;
}

}  // namespace

TEST_CASE("fit's cascade gives dlib::shape_predictor's points exactly, on boxes in and across the frame") {
  dlib::shape_predictor sp;
  {
    std::ifstream in(LandmarkDetector::kDefaultPredictor, std::ios::binary);
    REQUIRE(in);
    dlib::deserialize(sp, in);
  }
  LandmarkDetector& det = fbtest::detector();
  int fits = 0, edge = 0;
  for (const char* photo : {"astronaut.png", "messi5.jpg"}) {
    const cv::Mat img = cv::imread(fbtest::require_photo(photo));
    REQUIRE(!img.empty());
    cv::Mat gray;
    cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
    std::vector<cv::Rect2f> faces;
    for (int up = 0; up <= 1 && faces.empty(); ++up) faces = det.detect_faces(img, up);
    REQUIRE(!faces.empty());
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> jitter(-0.25f, 0.25f), grow(0.8f, 1.3f);
    for (int n = 0; n < 12; ++n) {
      cv::Rect2f box = faces[0];
      const float g = n == 0 ? 1.0f : grow(rng);
      box.x += jitter(rng) * box.width;
      box.y += jitter(rng) * box.height;
      box.width *= g;
      box.height *= g;
      if (n >= 9) box.x = n == 9 ? -0.3f * box.width : static_cast<float>(img.cols) - 0.7f * box.width;  // off the edge
      if (box.x < 0 || box.x + box.width > img.cols || box.y < 0 || box.y + box.height > img.rows) ++edge;
      const struct {
        SubPixel method;
        double k;
      } methods[] = {{SubPixel::kNone, 1}, {SubPixel::kUpscale2, 2}, {SubPixel::kUpscale4, 4}};
      for (const auto& m : methods) {
        const Landmarks68 got = det.fit(img, box, m.method);
        const auto want = reference(sp, gray, box, m.k, {0, 0});
        int same = 0;
        for (int i = 0; i < kNumLandmarks; ++i) same += got.pt[static_cast<size_t>(i)] == want[static_cast<size_t>(i)];
        INFO(photo << " box " << box << " k " << m.k);
        CHECK(same == kNumLandmarks);
        ++fits;
      }
      // kShift4: the mean of four fits on crops shifted by half pixels.
      std::array<cv::Point2f, kNumLandmarks> sum{};
      for (int s = 0; s < 4; ++s) {
        const auto one = reference(sp, gray, box, 1.0, {0.5 * (s & 1), 0.5 * (s >> 1)});
        for (int i = 0; i < kNumLandmarks; ++i) sum[static_cast<size_t>(i)] += one[static_cast<size_t>(i)];
      }
      const Landmarks68 got = det.fit(img, box, SubPixel::kShift4);
      int same = 0;
      for (int i = 0; i < kNumLandmarks; ++i) same += got.pt[static_cast<size_t>(i)] == sum[static_cast<size_t>(i)] * 0.25f;
      CHECK(same == kNumLandmarks);
      ++fits;
    }
  }
  CHECK(fits == 96);
  CHECK(edge >= 4);
}
