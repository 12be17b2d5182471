// faceboothd: the kiosk's live composite preview — a fast per-frame
// approximation of the result, the camera's face put into the
// active prepared target while the visitor waits and while the take records.
//
// Contract: CompositePreview(model, mask, parse) holds nothing of a target
//   until set_target(dir) reads a prepared folder (its target.json and its
//   clip, decoded once: at most `max_frames` frames are kept; a longer target
//   cycles through its first `max_frames`). compose(source frame, its tracked
//   state, the tracker's identity, index) returns a frame of the target's size:
//   target frame j = index mod the kept frames (no retime), and where both
//   faces are tracked, the source face (the model with that identity and the
//   state's expression and viseme weights, in the state's pose) put into
//   target frame j by the pipeline's own stages, with nothing of the
//   paper's post-take work (no graph cut, no temporal smoothing):
//     align_frame (Eq. 5, the cover scale of the two neutral faces)
//     → with the parse, once the visitor's parse model exists: the aligned
//       source (its own colours, before the gain) parsed at 32 px an eye
//       distance (FaceParser, one per visitor); its foreign pixels
//       (foreign_mask: its occluders, its hair above the eyes) less the
//       brow_guard leave the source side pixel by pixel, and its foreign
//       vertices outside default_core leave the region, as replay's do
//     → colour transfer: robust samples of both images over the valid pixels
//       (robust_vertex_colours on 5×5 patches), gain_field refitted every
//       4th composite — the field lives on the mesh, so it follows the face
//       and is reused in between —, apply_gain
//     → blend_frame with the mask's vertices (valid samples in both, less the
//       mask's boundary loop, so the seam runs just inside the rendered face)
//       as the source side: the mask's own boundary is the seam, as replay's
//       comparator (a) — no graph cut, no smoothing in time —; the samples'
//       seam differences, trusted where both show skin; ratio membrane,
//       feathered
//     → with the parse: the target frame's glasses, hands and hair reaching
//       in put back over the new face (overlay_target_front).
//   Where either face is not tracked, target frame j unchanged.
//   Per target frame, its pose, projected vertices, inter-ocular distance
//   and (with the parse) its front parts are computed once in set_target and
//   reused by every compose(): the target's parse model from 8 of its first
//   90 tracked kept frames at 32 px an eye distance (64 when it wears
//   glasses), each kept frame parsed once in order, and only the labels
//   that can come back in front (glasses, hair, occluders) kept, cropped to
//   their box.
//   The visitor's parse model: built from 5 tracked composites, every 2nd
//   from the first, in the camera frame (their own colours); until then the
//   source side is composed as without the parse. forget_visitor() (a new
//   visitor: the kiosk's tracker started afresh) drops it and its parser;
//   the next tracked composites build a new one. set_target keeps it.
// Cost (bench_preview, 640×480, a loaded 2-core machine): the parse adds
//   11–13 ms a composite (the source's parse, its masks, the front overlay,
//   whose cost is the region's box) beside 15–17 ms of align, colour and
//   blend (11–13 ms without it); once a visitor, their model's build (~15
//   ms, in one composite); set_target ~3 ms more a kept frame. Memory: the
//   front labels, target_parse_bytes() (docs/daemon.md has figures).
// Timing: compose() adds each stage's wall time into `timing` (if given).
// Faults: compose(…, faults) also fills CompositeFaults — the composite's
//   region, the source's foreign pixels in it, the target's rims kept — for
//   tests and benches. With the parse off the source is still parsed to
//   measure (its model built as with the parse); the target's front parts
//   are not made (no rim pixels).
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
  double parse_ms = 0;  // the source's parse and mask, the target's front parts put back, a visitor model's build
  int64_t composited = 0, passed_through = 0;  // frames with a face put in / target frame shown as is
};

// What one composite did, measured (compose's `faults`).
struct CompositeFaults {
  cv::Mat region;               // CV_8U frame-sized: where the composite may differ from the target frame
  cv::Mat source_foreign_mask;  // CV_8U frame-sized: the source's foreign pixels less the brow guard; empty: no visitor model yet
  int64_t source_foreign = -1;  // of them inside region; -1: no visitor model yet
  // The target's rims and occluders kept (occluder_kept over rim_labels of its parse, inside region); pixels 0: none.
  int64_t target_rim_pixels = 0;
  double target_rims_kept = 0, target_rims_worst_side = 0;
  bool visitor_model = false;   // the visitor's parse model was in use
};

class CompositePreview {
 public:
  // parse: use the face parse (replay.parse); false composes as replay --parse off.
  explicit CompositePreview(const FaceModel& model, std::string mask = "face", bool parse = true);
  ~CompositePreview();
  CompositePreview(const CompositePreview&) = delete;
  CompositePreview& operator=(const CompositePreview&) = delete;

  static constexpr int kDefaultMaxFrames = 150;  // 5 s at 30 fps: ~140 MB of 640×480 frames
  void set_target(const std::string& dir, int max_frames = kDefaultMaxFrames);
  const std::string& target() const;  // the folder set, "" before
  int target_frames() const;          // frames kept
  size_t target_parse_bytes() const;  // the kept frames' front labels (0 without the parse)
  void forget_visitor();              // a new visitor: their parse model is built afresh

  cv::Mat compose(const cv::Mat& source, const FaceState& state, const Eigen::VectorXf& identity, int64_t index,
                  CompositeTiming* timing = nullptr, CompositeFaults* faults = nullptr);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace facebooth::daemon
