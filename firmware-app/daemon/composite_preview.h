// faceboothd: the kiosk's live composite preview — a fast per-frame
// approximation of the result, the camera's face put into the
// active prepared target while the visitor waits and while the take records.
//
// Contract: CompositePreview(model) holds nothing of a target until
//   set_target(dir) reads a prepared folder (its target.json and its clip,
//   decoded once: at most `max_frames` frames are kept; a longer target
//   cycles through its first `max_frames`). compose(source frame, its tracked
//   state, the tracker's identity, index) returns a frame of the target's size:
//   target frame j = index mod the kept frames (no retime), and where both
//   faces are tracked, the source face (the model with that identity and the
//   state's expression and viseme weights, in the state's pose) put into
//   target frame j by the pipeline's own stages, with nothing of the
//   paper's post-take work (no graph cut, no temporal smoothing):
//     align_frame (Eq. 5, the cover scale of the two neutral faces)
//     → colour transfer: robust samples of both images over the valid pixels
//       (robust_vertex_colours on 5×5 patches), gain_field refitted every
//       4th composite — the field lives on the mesh, so it follows the face
//       and is reused in between —, apply_gain
//     → blend_frame with the mask's vertices (valid samples in both, less the
//       mask's boundary loop, so the seam runs just inside the rendered face)
//       as the source side: the mask's own boundary is the seam, as replay's
//       comparator (a) — no graph cut, no smoothing in time —; the samples'
//       seam differences, trusted where both show skin; ratio membrane,
//       feathered.
//   Where either face is not tracked, target frame j unchanged.
//   Per target frame, its pose, projected vertices and inter-ocular distance
//   are computed once in set_target and reused by every compose().
// Timing: compose() adds each stage's wall time into `timing` (if given).
// Errors: set_target throws Error naming the folder (not prepared, unreadable clip).
// Threads: one CompositePreview per thread; the model is shared read-only.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/model/model.h"
#include "pipeline/track/track.h"

namespace facebooth::daemon {

struct CompositeTiming {
  double align_ms = 0, colour_ms = 0, blend_ms = 0;
  int64_t composited = 0, passed_through = 0;  // frames with a face put in / target frame shown as is
};

class CompositePreview {
 public:
  explicit CompositePreview(const FaceModel& model, std::string mask = "face");
  ~CompositePreview();
  CompositePreview(const CompositePreview&) = delete;
  CompositePreview& operator=(const CompositePreview&) = delete;

  static constexpr int kDefaultMaxFrames = 150;  // 5 s at 30 fps: ~140 MB of 640×480 frames
  void set_target(const std::string& dir, int max_frames = kDefaultMaxFrames);
  const std::string& target() const;  // the folder set, "" before
  int target_frames() const;          // frames kept

  cv::Mat compose(const cv::Mat& source, const FaceState& state, const Eigen::VectorXf& identity, int64_t index,
                  CompositeTiming* timing = nullptr);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace facebooth::daemon
