// The descriptor on the two fetched photos: different people are far apart,
// the same photo moved, scaled and turned (and re-detected) stays close; the
// batch is the single call; the arithmetic and the argument errors.
#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "tests/identity/identity_test_util.h"

using namespace facebooth;

namespace {

struct Face {
  cv::Mat bgr;
  std::array<cv::Point2f, 68> lm;
};

Face face_of(const std::string& photo) {
  Face f;
  f.bgr = fbtest::read_photo(photo);
  f.lm = fbtest::landmarks_of(f.bgr, photo);
  return f;
}

// The photo turned by `deg` about its centre, scaled by `s`, shifted by (dx, dy), on black.
cv::Mat warped(const cv::Mat& img, double deg, double s, double dx, double dy) {
  cv::Mat m = cv::getRotationMatrix2D(cv::Point2f(img.cols / 2.0f, img.rows / 2.0f), deg, s);
  m.at<double>(0, 2) += dx;
  m.at<double>(1, 2) += dy;
  cv::Mat out;
  cv::warpAffine(img, out, m, img.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  return out;
}

}  // namespace

TEST_CASE("two different people are farther apart than dlib's 0.6", "[identity][photos]") {
  const auto& net = fbtest::descriptor_net();
  const Face a = face_of("astronaut.png"), m = face_of("messi5.jpg");
  const float d = descriptor_distance(net.describe(a.bgr, a.lm), net.describe(m.bgr, m.lm));
  std::printf("astronaut vs messi5: %.3f\n", d);
  CHECK(d > 0.6f);
}

TEST_CASE("the same photo shifted, scaled and turned, re-detected, stays within 0.4", "[identity][photos]") {
  const auto& net = fbtest::descriptor_net();
  struct Warp {
    double deg, s, dx, dy;
  };
  const Warp warps[] = {{0, 1.0, 17.3, -9.6}, {6, 1.0, 0, 0}, {-5, 1.15, -12.5, 8.2}, {3, 0.85, 6.7, 4.1}};
  for (const char* photo : {"astronaut.png", "messi5.jpg"}) {
    const Face f = face_of(photo);
    const FaceDescriptor ref = net.describe(f.bgr, f.lm);
    for (const Warp& w : warps) {
      const cv::Mat img = warped(f.bgr, w.deg, w.s, w.dx, w.dy);
      const FaceDescriptor d = net.describe(img, fbtest::landmarks_of(img, photo));
      const float dist = descriptor_distance(ref, d);
      std::printf("%s rotated %+.0f deg, scaled %.2f, shifted (%+.1f, %+.1f): %.3f\n", photo, w.deg, w.s, w.dx, w.dy,
                  dist);
      CHECK(dist < 0.4f);
      CHECK(dist > 0.0f);  // a real re-detection, not the same pixels
    }
  }
}

TEST_CASE("one batched forward pass gives the one-by-one descriptors", "[identity][photos]") {
  const auto& net = fbtest::descriptor_net();
  const Face a = face_of("astronaut.png"), m = face_of("messi5.jpg");
  const cv::Mat turned = warped(a.bgr, 4, 1.1, 5, -3);
  const std::vector<cv::Mat> imgs{a.bgr, m.bgr, turned, a.bgr};
  const std::vector<std::array<cv::Point2f, 68>> lms{a.lm, m.lm, fbtest::landmarks_of(turned, "turned"), a.lm};
  const auto batch = net.describe(imgs, lms);
  REQUIRE(batch.size() == imgs.size());
  double worst = 0;
  for (size_t i = 0; i < imgs.size(); ++i) worst = std::max(worst, fbtest::max_abs_diff(batch[i], net.describe(imgs[i], lms[i])));
  std::printf("batched vs single: max |diff| %.2e\n", worst);
  CHECK(worst < 1e-6);
  CHECK(descriptor_distance(batch[0], batch[1]) > 0.6f);  // the batch kept the faces apart
  CHECK(net.describe(std::vector<cv::Mat>{}, {}).empty());
  CHECK_THROWS_AS(net.describe(imgs, {a.lm}), Error);
}

TEST_CASE("describe() rejects what is not an 8-bit BGR frame", "[identity][photos]") {
  const auto& net = fbtest::descriptor_net();
  const Face a = face_of("astronaut.png");
  cv::Mat gray;
  cv::cvtColor(a.bgr, gray, cv::COLOR_BGR2GRAY);
  CHECK_THROWS_AS(net.describe(gray, a.lm), Error);
  CHECK_THROWS_AS(net.describe(cv::Mat(), a.lm), Error);
  cv::Mat f32;
  a.bgr.convertTo(f32, CV_32FC3);
  CHECK_THROWS_AS(net.describe(f32, a.lm), Error);
}

TEST_CASE("measure: one describe() call", "[identity][photos]") {
  // Wall time and this process's CPU time (the machine is shared: CPU time is the
  // one-core cost even when other jobs compete for the cores).
  struct Clock {
    std::chrono::steady_clock::time_point wall = std::chrono::steady_clock::now();
    std::clock_t cpu = std::clock();
    double wall_ms() const { return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall).count(); }
    double cpu_ms() const { return 1000.0 * static_cast<double>(std::clock() - cpu) / CLOCKS_PER_SEC; }
  };
  Clock load;
  const FaceDescriptorNet net(fbtest::converted_net_path());
  std::printf("load: %.0f ms wall, %.0f ms CPU\n", load.wall_ms(), load.cpu_ms());
  const Face a = face_of("astronaut.png");
  (void)net.describe(a.bgr, a.lm);  // warm-up: buffers
  constexpr int kRuns = 5;
  Clock one;
  FaceDescriptor d{};
  for (int i = 0; i < kRuns; ++i) d = net.describe(a.bgr, a.lm);
  const double wall = one.wall_ms() / kRuns, cpu = one.cpu_ms() / kRuns;
  Clock batch;
  (void)net.describe(std::vector<cv::Mat>(4, a.bgr), std::vector<std::array<cv::Point2f, 68>>(4, a.lm));
  std::printf("describe(): %.1f ms wall, %.1f ms CPU per face (512x512 frame, mean of %d); batch of 4: %.1f ms CPU per face\n",
              wall, cpu, kRuns, batch.cpu_ms() / 4);
  CHECK(descriptor_distance(d, net.describe(a.bgr, a.lm)) == 0.0f);  // deterministic
  CHECK(cpu > 0);
}

TEST_CASE("descriptor_distance is Euclidean and mean_descriptor the plain mean", "[identity]") {
  FaceDescriptor a{}, b{};
  a[0] = 3;
  b[1] = 4;
  CHECK(descriptor_distance(a, b) == Approx(5.0f));
  CHECK(descriptor_distance(b, a) == descriptor_distance(a, b));
  CHECK(descriptor_distance(a, a) == 0.0f);
  const FaceDescriptor m = mean_descriptor({a, b});
  CHECK(m[0] == Approx(1.5f));
  CHECK(m[1] == Approx(2.0f));
  CHECK(m[2] == 0.0f);
  // Not renormalised: |mean| = 2.5, not 1.
  CHECK(descriptor_distance(m, FaceDescriptor{}) == Approx(2.5f));
  CHECK_THROWS_AS(mean_descriptor({}), Error);
}
