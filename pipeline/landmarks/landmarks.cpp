// The only translation unit that includes dlib (each dlib include costs
// 6-15 s of compile time); everything else sees OpenCV types only.
#include "pipeline/landmarks/landmarks.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <vector>

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/opencv/cv_image.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/landmarks/resample.h"

namespace facebooth {

struct LandmarkDetector::Impl {
  std::shared_ptr<const dlib::shape_predictor> predictor;  // immutable, shared by clones
  // dlib builds its HOG detector by decoding a compressed string (~0.3 s);
  // clones copy the decoded one (microseconds). The copy is each clone's own:
  // dlib's detector keeps scratch buffers, so one is not shared across threads.
  std::shared_ptr<const dlib::frontal_face_detector> decoded;
  dlib::frontal_face_detector detector;
};

namespace {

cv::Mat to_gray(const cv::Mat& img, const char* what) {
  if (img.empty() || img.depth() != CV_8U || (img.channels() != 1 && img.channels() != 3))
    throw Error(what, "expected a non-empty 8-bit BGR or gray image");
  if (img.channels() == 1) return img;
  cv::Mat gray;
  cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
  return gray;
}

dlib::rectangle to_dlib(const cv::Rect2f& r) {
  return dlib::rectangle(std::lround(r.x), std::lround(r.y), std::lround(r.x + r.width),
                         std::lround(r.y + r.height));
}

// One predictor run on `gray` viewed through the map p_img = p_crop / k + origin:
// the crop is resampled bilinearly (as warpAffine: integer = pixel centre, the
// same convention as dlib's points), so the predictor's whole-pixel output is
// 1/k px in the image.
std::array<cv::Point2f, kNumLandmarks> fit_on_crop(const dlib::shape_predictor& sp,
                                                  const cv::Mat& gray, const cv::Rect2f& box,
                                                  double k, cv::Point2d shift) {
  // The predictor reads pixels around the current shape, which reaches a
  // little beyond the box (chin, brows): half a box of margin is plenty.
  const double mx = 0.5 * box.width, my = 0.5 * box.height;
  const cv::Point2d origin(std::floor(box.x - mx) + shift.x, std::floor(box.y - my) + shift.y);
  const cv::Size size(static_cast<int>(std::ceil((box.width + 2 * mx + 2) * k)),
                      static_cast<int>(std::ceil((box.height + 2 * my + 2) * k)));
  // crop = k * (img - origin), 0 outside the image (dlib reads 0 there too):
  // warpAffine's bytes, without its cost (resample.h).
  const cv::Mat crop = landmarks_detail::resample_crop(gray, origin, k, size);
  const cv::Rect2f cbox(static_cast<float>(k * (box.x - origin.x)),
                        static_cast<float>(k * (box.y - origin.y)),
                        static_cast<float>(k * box.width), static_cast<float>(k * box.height));
  const dlib::cv_image<unsigned char> view(crop);
  const dlib::full_object_detection det = sp(view, to_dlib(cbox));
  std::array<cv::Point2f, kNumLandmarks> out{};
  for (int i = 0; i < kNumLandmarks; ++i) {
    const dlib::point p = det.part(static_cast<unsigned long>(i));
    out[static_cast<size_t>(i)] = cv::Point2f(static_cast<float>(p.x() / k + origin.x),
                                              static_cast<float>(p.y() / k + origin.y));
  }
  return out;
}

}  // namespace

LandmarkDetector::LandmarkDetector(const std::string& predictor_path) : impl_(std::make_unique<Impl>()) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(predictor_path, ec))
    throw Error(predictor_path, "dlib 68-point shape predictor not found (install libdlib-data)");
  // dlib decodes its HOG detector (~0.3 s) on a second thread while this one
  // reads the predictor (~0.6 s): a CLI run starts that much sooner.
  std::future<dlib::frontal_face_detector> hog =
      std::async(std::launch::async, [] { return dlib::get_frontal_face_detector(); });
  std::vector<char> buffer(1 << 20);  // the stream's reads in megabytes, not its default 8 KB
  std::ifstream in;
  in.rdbuf()->pubsetbuf(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  in.open(predictor_path, std::ios::binary);
  if (!in) throw Error(predictor_path, "cannot open the dlib shape predictor for reading");
  auto sp = std::make_shared<dlib::shape_predictor>();
  try {
    dlib::deserialize(*sp, in);
  } catch (const std::exception&) {
    // dlib's message is multi-line and internal; ours names the file.
    throw Error(predictor_path, "not a dlib shape predictor (corrupt or wrong file)");
  }
  if (sp->num_parts() != kNumLandmarks)
    throw Error(predictor_path, "shape predictor has " + std::to_string(sp->num_parts()) +
                                    " parts, expected 68 (iBUG)");
  impl_->predictor = std::move(sp);
  impl_->decoded = std::make_shared<const dlib::frontal_face_detector>(hog.get());
  impl_->detector = *impl_->decoded;
}

LandmarkDetector::LandmarkDetector(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LandmarkDetector::~LandmarkDetector() = default;
LandmarkDetector::LandmarkDetector(LandmarkDetector&&) noexcept = default;
LandmarkDetector& LandmarkDetector::operator=(LandmarkDetector&&) noexcept = default;

LandmarkDetector LandmarkDetector::clone() const {
  auto impl = std::make_unique<Impl>();
  impl->predictor = impl_->predictor;
  impl->decoded = impl_->decoded;
  impl->detector = *impl->decoded;
  return LandmarkDetector(std::move(impl));
}

std::vector<cv::Rect2f> LandmarkDetector::detect_faces(const cv::Mat& bgr, int upsample) {
  if (upsample < 0 || upsample > 3) throw Error("detect_faces", "upsample must be 0..3");
  cv::Mat gray = to_gray(bgr, "detect_faces");
  const double f = std::ldexp(1.0, upsample);
  if (upsample > 0) cv::resize(gray, gray, cv::Size(), f, f, cv::INTER_LINEAR);
  const dlib::cv_image<unsigned char> view(gray);
  const std::vector<dlib::rectangle> rects = impl_->detector(view);
  std::vector<cv::Rect2f> out;
  out.reserve(rects.size());
  for (const auto& r : rects) {
    // cv::resize maps upscaled pixel u to (u + 0.5) / f - 0.5.
    const auto back = [f](long u) { return static_cast<float>((static_cast<double>(u) + 0.5) / f - 0.5); };
    const float l = back(r.left()), t = back(r.top());
    out.emplace_back(l, t, back(r.right()) - l, back(r.bottom()) - t);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const cv::Rect2f& a, const cv::Rect2f& b) { return a.area() > b.area(); });
  return out;
}

Landmarks68 LandmarkDetector::fit(const cv::Mat& bgr, const cv::Rect2f& box, SubPixel method) const {
  if (!(box.width > 1 && box.height > 1)) throw Error("fit", "face box is empty");
  const cv::Mat gray = to_gray(bgr, "fit");
  const dlib::shape_predictor& sp = *impl_->predictor;
  Landmarks68 lm;
  lm.box = box;
  switch (method) {
    case SubPixel::kNone: lm.pt = fit_on_crop(sp, gray, box, 1.0, {0, 0}); break;
    case SubPixel::kUpscale2: lm.pt = fit_on_crop(sp, gray, box, 2.0, {0, 0}); break;
    case SubPixel::kUpscale4: lm.pt = fit_on_crop(sp, gray, box, 4.0, {0, 0}); break;
    case SubPixel::kShift4: {
      std::array<cv::Point2f, kNumLandmarks> sum{};
      for (int s = 0; s < 4; ++s) {
        const auto one = fit_on_crop(sp, gray, box, 1.0, {0.5 * (s & 1), 0.5 * (s >> 1)});
        for (int i = 0; i < kNumLandmarks; ++i) sum[static_cast<size_t>(i)] += one[static_cast<size_t>(i)];
      }
      for (auto& p : sum) p *= 0.25f;
      lm.pt = sum;
      break;
    }
  }
  return lm;
}

cv::Rect2f box_from_landmarks(const Landmarks68& lm) {
  // dlib's boxes are square. Model: centre = centroid + (kX, kY) * spread,
  // side = kSide * spread, spread = RMS distance of the 68 points from their
  // centroid (rotation-invariant). Constants: mean over dlib's own
  // detections and fits on generated frames of both fixture photos (tests/
  // landmarks, "measure: box_from_landmarks calibration": side 2.70-2.73,
  // x -0.035..0, y -0.13..-0.14 over 40 faces). kX is 0 by symmetry; what was
  // measured is the photos' slight yaw.
  constexpr double kSide = 2.72, kX = 0.0, kY = -0.14;
  cv::Point2d c(0, 0);
  for (const auto& p : lm.pt) c += cv::Point2d(p.x, p.y);
  c *= 1.0 / kNumLandmarks;
  double ss = 0;
  for (const auto& p : lm.pt) ss += (p.x - c.x) * (p.x - c.x) + (p.y - c.y) * (p.y - c.y);
  const double spread = std::sqrt(ss / kNumLandmarks);
  const double side = kSide * spread;
  const cv::Point2d centre = c + cv::Point2d(kX * spread, kY * spread);
  return cv::Rect2f(static_cast<float>(centre.x - side / 2), static_cast<float>(centre.y - side / 2),
                    static_cast<float>(side), static_cast<float>(side));
}

float inner_lip_gap(const Landmarks68& lm) {
  const auto d = [&](int a, int b) { return static_cast<float>(cv::norm(lm.pt[static_cast<size_t>(a)] - lm.pt[static_cast<size_t>(b)])); };
  return (d(62, 66) + d(61, 67) + d(63, 65)) / 3.0f;
}

}  // namespace facebooth
