// SlidingSeam (seam.h): solve_seam over a sliding window of frames whose
// earlier labels are fixed.
#include <algorithm>
#include <string>

#include "pipeline/common/error.h"
#include "pipeline/seam/seam.h"

namespace facebooth {

SlidingSeam::SlidingSeam(const SeamProblem& shape, int window, int step)
    : window_(static_cast<size_t>(std::max(window, 1))), step_(static_cast<size_t>(std::max(step, 1))) {
  if (window < 1 || step < 1 || step > window)
    throw Error("seam problem", "sliding window " + std::to_string(window) + " with step " + std::to_string(step) +
                                    " (need 1 <= step <= window)");
  shape_.vertex_count = shape.vertex_count;
  shape_.edges = shape.edges;
  shape_.target_hard = shape.target_hard;
  shape_.temporal = shape.temporal;
  shape_.epsilon = shape.epsilon;
  shape_.lambda = shape.lambda;
  if (!shape_.temporal) window_ = 0, step_ = 1;  // no temporal edges: each frame on its own, as it comes
}

bool SlidingSeam::push(std::vector<cv::Vec3f> source, std::vector<cv::Vec3f> target, std::vector<uint8_t> active,
                       std::vector<int32_t> source_hard, bool may_cut) {
  Frame f;
  f.source = std::move(source);
  f.target = std::move(target);
  f.active = std::move(active);
  f.hard = std::move(source_hard);
  frames_.push_back(std::move(f));
  if (!may_cut || pushed() - fixed_ <= window_) return false;
  cut(fixed_ + step_);
  return true;
}

void SlidingSeam::finish() {
  if (fixed_ < pushed()) cut(pushed());
}

// Drops the frames before the last fixed one, cuts frames fixed_ …
// pushed() − 1 (with frame fixed_ − 1 as the fixed frame 0), keeps every
// frame's labels and fixes those before `fix_until`.
void SlidingSeam::cut(size_t fix_until) {
  const size_t from = fixed_ > 0 ? fixed_ - 1 : 0;  // the problem's frame 0
  while (first_ < from) {  // frames fixed before the last fixed one are no longer needed
    frames_.pop_front();
    ++first_;
  }
  SeamProblem p = shape_;
  const size_t n = pushed() - from;
  p.source.resize(n);
  p.target.resize(n);
  p.active.resize(n);
  p.source_hard.resize(n);
  for (size_t t = 0; t < n; ++t) {
    const Frame& f = frames_[from + t - first_];
    p.source[t] = f.source;
    p.target[t] = f.target;
    p.active[t] = f.active;
    p.source_hard[t] = f.hard;
  }
  if (fixed_ > 0) p.first_frame_labels = frames_[from - first_].labels;
  SeamLabels l = solve_seam(p);
  lambda_ = l.lambda;
  ++cuts_;
  for (size_t t = fixed_ > 0 ? 1 : 0; t < n; ++t) frames_[from + t - first_].labels = std::move(l.source[t]);
  fixed_ = std::min(fix_until, pushed());
}

}  // namespace facebooth
