// facebooth landmarks: faces and their 68 iBUG landmarks, with sub-pixel positions.
//
// Contract:
// - LandmarkDetector(path) loads dlib's 68-point shape predictor (default:
//   kDefaultPredictor, from Debian's libdlib-data) and dlib's HOG frontal face
//   detector. Throws Error("<path>: <problem>") when the file is missing, not
//   readable, not a dlib shape predictor, or not a 68-point one.
// - detect_faces(bgr, upsample): upright frontal faces in an 8-bit BGR (or
//   gray) image, largest first; empty when there is none. upsample (0..3)
//   doubles the image that many times before scanning: HOG finds faces down to
//   ~80 px at 0, ~40 px at 1. Errors: Error on an empty/non-8-bit image or
//   upsample out of range.
// - fit(bgr, box, method): the 68 points in iBUG order (0-16 jaw, 17-26 brows,
//   27-35 nose, 36-47 eyes, 48-59 outer lips, 60-67 inner lips) in image pixel
//   coordinates (integer = pixel centre), with sub-pixel precision: dlib
//   rounds its output to whole pixels, so by default (kShift4) the predictor
//   runs on four crops around the box shifted by half pixels and the four
//   fits, mapped back, are averaged (see SubPixel for the alternatives and the
//   numbers). The box may come from detect_faces() or from
//   box_from_landmarks() of the previous frame.
// - Boxes: x,y = top-left corner, (x+w, y+h) = bottom-right corner, both in
//   the same pixel-centre coordinates as the points (dlib's left/top/right/bottom).
// - box_from_landmarks(lm): the box detect_faces() would give for that face
//   (calibrated on dlib's own fits), so a tracker can seed the next frame
//   without re-detecting.
// Threads: a LandmarkDetector is NOT thread-safe (dlib's HOG scanner keeps
// scratch state). Use one per thread: clone() is cheap (it shares the loaded,
// immutable predictor — ~70 MB, ~0.6 s to read, the HOG detector decoded
// beside it — and copies the decoded detector).
// Cost (one core): detect_faces ~40 ms at 512x512, upsample 0 (x~4 per
// upsample step); fit ~1.5 ms with kUpscale2 in the tracker at 640x480
// (perf of `facebooth track`, 300 frames), about the same for every k: the
// cascade reads ~6000 pixels of the crop, computed on demand; kShift4 is four
// fits. With dlib's own evaluator and a warpAffine crop it was ~6 ms + ~7 ms.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace facebooth {

inline constexpr int kNumLandmarks = 68;

struct Landmarks68 {
  std::array<cv::Point2f, kNumLandmarks> pt{};
  cv::Rect2f box;  // the box the fit was made from
};

// How fit() recovers sub-pixel positions from dlib's whole-pixel output.
// Measured on generated still faces (320x320, jaw 112 px) moving by up to
// 0.6 px, noise sigma 1.5, box tracked from the previous fit (tests/landmarks,
// "measure: sub-pixel methods"): RMS error vs truth / RMS frame-to-frame
// jitter of the error, px:
//                 astronaut      messi5
//   kNone          0.66 / 0.72    0.94 / 0.98
//   kUpscale2      0.57 / 0.46    0.72 / 0.65
//   kUpscale4      0.56 / 0.42    0.63 / 0.52
//   kShift4        0.46 / 0.35    0.71 / 0.45
// kShift4 has the lowest jitter everywhere and the lowest error but for one
// case, at ~4 fits' cost; kUpscale4 is the cheap second. What is left
// (~0.5 px) is the predictor's own error, not rounding's.
enum class SubPixel {
  kNone,      // dlib as is: points rounded to whole pixels
  kUpscale2,  // predictor on a 2x bilinear upscale of the crop: 1/2 px steps
  kUpscale4,  // same at 4x: 1/4 px steps
  kShift4,    // mean of 4 fits on crops shifted by (0|0.5, 0|0.5) px (default)
};

class LandmarkDetector {
 public:
  static constexpr const char* kDefaultPredictor =
      "/usr/share/dlib/shape_predictor_68_face_landmarks.dat";

  explicit LandmarkDetector(const std::string& predictor_path = kDefaultPredictor);
  ~LandmarkDetector();
  LandmarkDetector(LandmarkDetector&&) noexcept;
  LandmarkDetector& operator=(LandmarkDetector&&) noexcept;
  LandmarkDetector(const LandmarkDetector&) = delete;
  LandmarkDetector& operator=(const LandmarkDetector&) = delete;

  // A detector for another thread, sharing this one's predictor.
  LandmarkDetector clone() const;

  std::vector<cv::Rect2f> detect_faces(const cv::Mat& bgr, int upsample = 0);
  Landmarks68 fit(const cv::Mat& bgr, const cv::Rect2f& box,
                  SubPixel method = SubPixel::kShift4) const;

 private:
  struct Impl;
  explicit LandmarkDetector(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

cv::Rect2f box_from_landmarks(const Landmarks68& lm);

// Mean distance between the inner lips (62-66, 61-67, 63-65) in px: the
// mouth-opening measure the fixtures and retiming use.
float inner_lip_gap(const Landmarks68& lm);

}  // namespace facebooth
