#include <catch2/catch.hpp>

#include <chrono>
#include <cstdio>
#include <fstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "tests/fixtures/fixture_test_util.h"

using namespace facebooth;
using namespace facebooth::fixtures;

namespace {

// A static face with tiny sub-pixel translations and sensor noise: the truth
// moves by fractions of a pixel, so whole-pixel rounding shows up as error
// and as frame-to-frame jitter.
FixtureSpec subpixel_spec(const std::string& photo, double noise = 1.5) {
  FixtureSpec s = FixtureSpec::still();
  s.photo = photo;
  s.frames = 12;
  s.fps = 10;
  s.translation_px = 0.6;
  s.head_hz_lo = 0.3;
  s.head_hz_hi = 0.9;
  s.noise_sigma = noise;
  s.seed = 7;
  return s;
}

enum class BoxFrom { kDetect, kTruth, kTrack };

struct FitStats {
  fbtest::ErrorStats err;
  double jitter = 0;  // RMS frame-to-frame change of (fit - truth), px
};

FitStats measure(const Sequence& q, SubPixel method, BoxFrom from) {
  auto& det = fbtest::detector();
  std::vector<Points68> got, want;
  cv::Rect2f prev;
  for (size_t k = 0; k < q.images.size(); ++k) {
    cv::Rect2f box;
    if (from == BoxFrom::kTruth) {
      Landmarks68 t;
      t.pt = q.truth[k].landmarks;
      box = box_from_landmarks(t);
    } else if (from == BoxFrom::kTrack && k > 0) {
      box = prev;
    } else {
      const auto faces = det.detect_faces(q.images[k], 0);
      REQUIRE(!faces.empty());
      box = faces.front();
    }
    const Landmarks68 lm = det.fit(q.images[k], box, method);
    prev = box_from_landmarks(lm);
    got.push_back(lm.pt);
    want.push_back(q.truth[k].landmarks);
  }
  FitStats s;
  s.err = fbtest::point_errors(got, want);
  double sq = 0;
  size_t n = 0;
  for (size_t k = 1; k < got.size(); ++k)
    for (size_t i = 0; i < got[k].size(); ++i) {
      const cv::Point2f d = (got[k][i] - want[k][i]) - (got[k - 1][i] - want[k - 1][i]);
      sq += d.dot(d);
      ++n;
    }
  s.jitter = std::sqrt(sq / static_cast<double>(n));
  return s;
}

}  // namespace

TEST_CASE("a missing or bad predictor file is one Error naming the file") {
  try {
    LandmarkDetector d("/nonexistent/sp68.dat");
    FAIL("no error");
  } catch (const Error& e) {
    CHECK(std::string(e.what()).find("/nonexistent/sp68.dat") != std::string::npos);
  }
  const std::string bad = std::filesystem::temp_directory_path() / "facebooth-test-bad-predictor.dat";
  std::ofstream(bad) << "not a predictor\n";
  try {
    LandmarkDetector d(bad);
    FAIL("no error");
  } catch (const Error& e) {
    CHECK(std::string(e.what()).find(bad) != std::string::npos);
    CHECK(std::string(e.what()).find('\n') == std::string::npos);
  }
  std::filesystem::remove(bad);
}

TEST_CASE("detect and fit the photos, and box_from_landmarks reproduces the detector box") {
  for (const char* name : {"astronaut.png", "messi5.jpg"}) {
    const cv::Mat img = cv::imread(fbtest::require_photo(name));
    REQUIRE(!img.empty());
    auto& det = fbtest::detector();
    std::vector<cv::Rect2f> faces;
    for (int up = 0; up <= 1 && faces.empty(); ++up) faces = det.detect_faces(img, up);
    REQUIRE(faces.size() >= 1);
    for (size_t i = 1; i < faces.size(); ++i) CHECK(faces[i - 1].area() >= faces[i].area());
    const Landmarks68 lm = det.fit(img, faces[0]);
    // Anatomy, not numbers: eyes above the mouth, left eye left of the right.
    CHECK(lm.pt[36].x < lm.pt[45].x);
    CHECK(lm.pt[39].y < lm.pt[57].y);
    CHECK(lm.pt[30].y < lm.pt[51].y);
    // The box from the landmarks is near the detector's, and, what a tracker
    // needs, fitting from it gives the same landmarks.
    const cv::Rect2f b = box_from_landmarks(lm);
    const double iou = (b & faces[0]).area() / (b | faces[0]).area();
    const Landmarks68 again = det.fit(img, b);
    double diff = 0;
    for (int i = 0; i < kNumLandmarks; ++i) diff += cv::norm(again.pt[static_cast<size_t>(i)] - lm.pt[static_cast<size_t>(i)]) / kNumLandmarks;
    INFO(name << ": detector box " << faces[0] << ", from landmarks " << b << ", IoU " << iou);
    CHECK(iou > 0.7);
    CHECK(diff < 1.0);
    std::printf("%s: box %.0f px, IoU(detected, from landmarks) = %.3f, refit moves points by %.2f px\n", name,
                faces[0].width, iou, diff);
  }
}

TEST_CASE("clone() shares the predictor and gives the same fit") {
  const cv::Mat img = cv::imread(fbtest::require_photo("astronaut.png"));
  auto& det = fbtest::detector();
  LandmarkDetector other = det.clone();
  const auto faces = other.detect_faces(img, 0);
  REQUIRE(!faces.empty());
  const Landmarks68 a = det.fit(img, faces[0]), b = other.fit(img, faces[0]);
  for (int i = 0; i < kNumLandmarks; ++i) CHECK(a.pt[static_cast<size_t>(i)] == b.pt[static_cast<size_t>(i)]);
}

TEST_CASE("sub-pixel fit: lower error and jitter than dlib's whole-pixel fit") {
  const Sequence q = generate(subpixel_spec(fbtest::require_photo("astronaut.png")), fbtest::detector());
  const FitStats plain = measure(q, SubPixel::kNone, BoxFrom::kTrack);
  const FitStats up4 = measure(q, SubPixel::kUpscale4, BoxFrom::kTrack);
  const FitStats sub = measure(q, SubPixel::kShift4, BoxFrom::kTrack);  // the default
  std::printf("sub-pixel (astronaut, tracked box, rms error / jitter px): plain %.3f / %.3f, "
              "upscale4 %.3f / %.3f, shift4 %.3f / %.3f\n",
              plain.err.rms, plain.jitter, up4.err.rms, up4.jitter, sub.err.rms, sub.jitter);
  CHECK(sub.err.rms < plain.err.rms);
  CHECK(up4.err.rms < plain.err.rms);
  // Jitter is where rounding shows most: require a clear margin.
  CHECK(sub.jitter < 0.75 * plain.jitter);
  CHECK(up4.jitter < 0.75 * plain.jitter);
}

// Not run by default: the table behind SubPixel's default. ctest -R measure, or
// test_landmarks "[.measure]".
TEST_CASE("measure: sub-pixel methods x box sources", "[.measure]") {
  const char* method_names[] = {"none", "upscale2", "upscale4", "shift4"};
  const char* box_names[] = {"detect", "truth", "track"};
  for (const char* photo : {"astronaut.png", "messi5.jpg"})
    for (double noise : {0.0, 1.5}) {
      const Sequence q = generate(subpixel_spec(fbtest::require_photo(photo), noise), fbtest::detector());
      for (int b = 0; b < 3; ++b)
        for (int m = 0; m < 4; ++m) {
          const FitStats s = measure(q, static_cast<SubPixel>(m), static_cast<BoxFrom>(b));
          std::printf("%-14s noise=%.1f box=%-6s method=%-8s rms=%.3f mean=%.3f max=%.3f jitter=%.3f\n", photo, noise,
                      box_names[b], method_names[m], s.err.rms, s.err.mean, s.err.max, s.jitter);
        }
    }
}

TEST_CASE("measure: box_from_landmarks calibration", "[.measure]") {
  auto& det = fbtest::detector();
  double side = 0, dx = 0, dy = 0;
  int n = 0;
  for (const char* photo : {"astronaut.png", "messi5.jpg"}) {
    FixtureSpec s;
    s.photo = fbtest::require_photo(photo);
    s.frames = 20;
    s.fps = 5;
    const Sequence q = generate(s, det);
    for (const auto& img : q.images) {
      const auto faces = det.detect_faces(img, 0);
      if (faces.empty()) continue;
      const Landmarks68 lm = det.fit(img, faces[0]);
      cv::Point2d c(0, 0);
      for (const auto& p : lm.pt) c += cv::Point2d(p.x, p.y) / kNumLandmarks;
      double ss = 0;
      for (const auto& p : lm.pt) ss += std::pow(cv::norm(cv::Point2d(p.x, p.y) - c), 2) / kNumLandmarks;
      const double spread = std::sqrt(ss);
      const cv::Rect2f& f = faces[0];
      side += (f.width + f.height) / 2 / spread;
      dx += (f.x + f.width / 2 - c.x) / spread;
      dy += (f.y + f.height / 2 - c.y) / spread;
      ++n;
    }
  }
  std::printf("box calibration over %d faces: kSide=%.3f kX=%.3f kY=%.3f\n", n, side / n, dx / n, dy / n);
}

TEST_CASE("measure: fit cost per method", "[.measure]") {
  const cv::Mat img = cv::imread(fbtest::require_photo("astronaut.png"));
  auto& det = fbtest::detector();
  const auto t0 = std::chrono::steady_clock::now();
  const auto faces = det.detect_faces(img, 0);
  const auto t1 = std::chrono::steady_clock::now();
  REQUIRE(!faces.empty());
  std::printf("detect_faces 512x512 upsample 0: %.1f ms\n", std::chrono::duration<double, std::milli>(t1 - t0).count());
  const char* names[] = {"none", "upscale2", "upscale4", "shift4"};
  for (int m = 0; m < 4; ++m) {
    const auto a = std::chrono::steady_clock::now();
    for (int r = 0; r < 20; ++r) (void)det.fit(img, faces[0], static_cast<SubPixel>(m));
    const auto b = std::chrono::steady_clock::now();
    std::printf("fit %-8s: %.2f ms (box %.0f px)\n", names[m], std::chrono::duration<double, std::milli>(b - a).count() / 20, faces[0].width);
  }
}
