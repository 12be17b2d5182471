// facebooth blend: the temporal flicker on the face's crop — replay's
// `flicker` figure and the quality report's (quality.h).
//
// Takes: frame by frame, the target, one frame per output (the same count
//   every frame) and the mask of what to judge (CV_8U, ≠ 0 = the face; all
//   0 = no face this frame), all of one size.
// Guarantees: FlickerMeter's measure (blend.h: E(X) = the mean |X(t) −
//   X(t−1) warped by the target's flow| over mask(t); flicker = E(output) /
//   E(target), pooled over the steps; 1 = as steady as the target), on the
//   face only and at the face's own scale, so its cost does not grow with
//   the frame. Each step t−1 → t is measured in one crop of both frames: the
//   bounding box of mask(t−1) ∪ mask(t) (mask(t−1): the latest face before t
//   where t−1 has none, so a tracking gap's end is measured), padded by a
//   tenth of its larger side (at least 4 px, at least 32 px a side where the
//   frame allows) for the motion, shrunk by the least whole factor k that
//   brings its larger side to at most `crop_side` px (k×k block means, the
//   mask nearest; the crop trimmed to whole blocks; never enlarged). A step
//   whose mask(t) is empty adds nothing, nor one before the first face.
//   Of each frame the meter copies what the next step can use (the latest
//   face's box padded by a quarter of its larger side): a face that moves
//   further in one step is measured within that. flicker(), worst_frame(),
//   frames(): as FlickerMeter's.
// Cost: one DIS flow (medium preset) on ≤ crop_side² px and the crop's
//   resizes a step, whatever the frame size (the half-size frame it
//   replaced was 540×960 at 1080×1920); memory: two face crops per output.
// Errors: facebooth::Error "flicker: …" as FlickerMeter's (sizes, types,
//   counts; a target that never changes inside the masks).
// Thread-safety: one meter, one thread.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/blend/blend.h"

namespace facebooth {

class FaceFlickerMeter {
 public:
  static constexpr int kCropSide = 160;
  explicit FaceFlickerMeter(int outputs = 1, int crop_side = kCropSide);
  void add(const cv::Mat& target, const std::vector<cv::Mat>& outputs, const cv::Mat& mask);
  int frames() const { return pool_.frames; }
  double flicker(int output = 0) const;
  int worst_frame(int output = 0) const;

 private:
  int crop_side_;
  FlickerPool pool_;
  cv::Size size_;
  cv::Rect prev_box_;    // the latest face's mask's bounding box, up to t−1
  cv::Rect prev_kept_;   // what of frame t−1 is kept: prev_box_ padded (frame coordinates); empty before a face
  cv::Mat prev_target_;  // frame t−1 within prev_kept_
  std::vector<cv::Mat> prev_outputs_;
};

}  // namespace facebooth
