// facebooth quality: how believable a composite is — identity, colour
// artefacts, uncovered holes, seam visibility, flicker, face and background
// PSNR. One evaluator for `facebooth eval`, the daemon's
// per-take report and bench_quality; replay() could feed it the same way.
//
// Takes: result frames one at a time (QualityMeter::add_result), each with the
//   target frame it was composited into, that frame's 68 landmarks and its face
//   region mask (face_region_mask(): the model's "face" region rasterised at the
//   tracked vertices, as eval always drew it); the inputs' faces for the
//   references (add_source_face / add_target_face, any order, any number); and
//   optionally a FaceDescriptorNet (pipeline/identity). Nothing but per-frame
//   figures, 128-D descriptors and sparse colour histograms is kept: a clip
//   streams through. evaluate_result() does all of it for a result video and
//   the tracked clips (result frame t ↔ target frame t — retime source→target
//   or off; a result with more frames than the target is an Error — or a
//   given frame map, retime target→source).
// Guarantees — the figures (per result frame whose target face is tracked =
//   a "face frame"; untracked frames count only for flicker and background):
//   - identity: d_s(t), d_t(t) = descriptor_distance of the result face (the
//     descriptor taken at the TARGET's landmarks: the face sits where the
//     target's was) to the source's and the target's reference descriptor =
//     mean_descriptor over the faces added with `reference = true` or given
//     (reference_frames() picks ~10 evenly spaced tracked frames). At face
//     frames t with t % identity_stride == 0 (t: the result frame index). Means, the fraction
//     with d_s < d_t, the min margin min_t(d_t − d_s) (> 0: every evaluated
//     frame nearer the source). Unavailable (identity = false, a note says
//     why) without a net, without source references, or with no evaluated frame.
//   - artefacts: a result face pixel whose colour is far outside the colours
//     of both inputs' faces: its bin in a 3-D CIE Lab histogram (8-bit Lab,
//     colour_bins a channel) is not present in the source's face histogram nor
//     in the target's, each first thresholded (a bin is present when it holds
//     ≥ max(1, colour_min_fraction × that input's face pixels): codec noise is
//     not a colour of the face) then dilated by one bin (26-neighbourhood).
//     Without source faces, the target's alone. Counted exactly per frame.
//   - uncovered: result face pixels with every channel ≤ 8 where the target's
//     luma (BGR2GRAY) is ≥ 40: what a hole composited as black looks like.
//     Counted exactly per frame (independent of the artefact count), outside
//     the target's eyes and inner lips grown by half an eye's width
//     (hole_zone()): there the source's own pupils and open mouth are black
//     (seen on vr_4 -> d18 and vr_4 -> d10) and a hole cannot be told from
//     them by colour; replay's exact count (the aligned source's coverage,
//     replay metric "uncovered_composited") covers them.
//   - seam visibility, in 8-bit levels: D = result − target (BGR); the
//     changed region C = {max_c |D_c| > changed_level} opened 3×3 (codec specks),
//     closed with a 5×5 ellipse, restricted to the face zone (below), holes
//     filled (only the outer edge, where the composite meets the untouched
//     target, is a seam). At every edge pixel p of C (in C, a 4-neighbour not)
//     the step ‖mean_{C ∩ W(p)} D − mean_{W(p) \ C} D‖₂ over the 7×7 window
//     W(p): the colour jump of the difference across the edge, 3 px each
//     side. A frame's figure is the mean over its edge pixels (0 with no
//     changed region). A hard paste of a shifted patch gives about the shift;
//     a gradient-domain blend, where D falls smoothly to 0, a few levels
//     (tests/quality measures both). Limits: a hard edge of the source's own
//     texture lying on the composite edge reads as seam, and so does a changed
//     region cut by the face zone's edge (a composite leaking past the zone).
//   - face zone: dilate(face mask ∪ convex hull of the 68 target landmarks,
//     r = max(8, 5 % of the zone's bounding-box diagonal)) — where a composite
//     may legitimately differ (the classic swap composites the landmark hull).
//   - psnr_background: PSNR of result vs target outside the face zone (the
//     whole frame where no face is tracked), squared errors pooled over all
//     frames; also the worst frame. The composite must not touch it: ≥ 40 dB
//     expected, 100 = identical (JSON has no infinity; 100 dB is exact for 8 bits).
//   - psnr_face_vs_target: mean over face frames of psnr_inside(result,
//     target, face mask) (blend.h), each frame capped at 100 dB — for a
//     same-person replay, the self-replacement figure.
//   - flicker: FaceFlickerMeter (blend.h) inside the face mask, on the
//     face's crop at ≤ 160 px, as replay measures it: 1 = as steady as the target. NaN
//     (JSON null) with < 2 frames or a perfectly still target.
//     flicker_worst_frame: the result frame whose step from the one before
//     flickers most above the target's own (FaceFlickerMeter::worst_frame), −1
//     without flicker.
//   - parse figures (evaluate_result with a source and options.parse;
//     parse_figures.h): each clip's ParseModel from 8 frames of its first
//     3 s (as replay makes them; the target at 64 px an eye distance when it
//     wears glasses, else both at 32), 16 source faces spread over the clip
//     parsed for the source's brow contrast, every tracked target frame
//     parsed in order; per result face frame the source's hair on the
//     target's skin, the target's occluders kept, brow presence and the
//     target's brows showing, specks — QualityReport::parse, each with its
//     worst frame and its faulty frames. A parse error (a face it cannot
//     read) makes them unavailable, with its message as the note; the other
//     figures stand.
//   to_json(): nested objects, NaN as null; the keys `flicker` and
//   `psnr_face_vs_target` are the ones eval printed before.
// Cost (the loaded 2-core dev machine): evaluate_result without descriptors
//   ≈ 40 ms a frame at 700×700 (both videos decoded, the flicker flow on
//   the face's crop, the pixel work on the face's bounding box); a descriptor ≈ 0.17 s
//   (0.19 s one by one, batching is no faster), so identity_stride 1 more
//   than doubles it — eval defaults to 5, the daemon to 10. The parse
//   figures add ≈ 8–15 ms a result frame (a target parse, the figures on the
//   face's box) and ≈ 0.5 s for the models and the source's faces. Memory: a
//   few KB a frame (sparse histograms, descriptors), the 16 source faces'
//   boxes while the source streams.
// Errors: facebooth::Error "quality: <problem>" for wrong types or sizes;
//   evaluate_result: Error("<video>: <problem>") for unreadable or mismatched clips.
// Thread-safety: a QualityMeter is one stream's state; distinct meters
//   (with distinct nets: FaceDescriptorNet is not thread-safe) run concurrently.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "pipeline/blend/blend.h"
#include "pipeline/blend/face_flicker.h"
#include "pipeline/common/frame.h"
#include "pipeline/identity/identity.h"
#include "pipeline/model/model.h"
#include "pipeline/parse/parse.h"
#include "pipeline/quality/parse_figures.h"
#include "pipeline/track/track.h"

namespace facebooth {

struct QualityOptions {
  int identity_stride = 1;          // describe result frames t with t % N == 0 (and a face); 0 = none
  int reference_frames = 10;        // faces per input for its mean descriptor (reference_frames())
  int colour_bins = 16;             // Lab bins a channel (16 levels of 8-bit Lab each)
  double colour_min_fraction = 1e-5;  // a reference bin is present with ≥ this share of its pixels
  int changed_level = 8;            // |result − target| above this in any channel: changed (seam)
  bool flicker = true;              // false: skip the optical flow (flicker = NaN)
  std::function<void(double fraction)> on_progress;  // evaluate_result: after each result frame (e.g. a watchdog)
  // evaluate_result with a source: the parse figures (parse_figures.h).
  bool parse = true;
  // evaluate_result: PNGs of the worst frames (artefacts, uncovered, seam,
  // background) drawn by QualityMeter::draw, and of the parse figures'
  // (source_hair, occluders, brows_missing, brows_showing, specks) drawn by
  // ParseMeter, as <kind>_<frame>.png; empty: none.
  std::string debug_dir;
};

// One face in one frame: the frame, its face region, its landmarks.
struct FaceFrame {
  cv::Mat image;  // CV_8UC3 BGR
  cv::Mat mask;   // CV_8U of the image's size, ≠ 0 = face; empty = no face tracked here
  std::optional<std::array<cv::Point2f, 68>> landmarks;  // nullopt = none (no descriptor, no hull)
};

struct QualityReport {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  int64_t frames = 0;       // result frames seen
  int64_t face_frames = 0;  // of which the target face was tracked

  bool identity = false;      // the identity figures below are measured
  std::string identity_note;  // why not, when !identity
  int64_t identity_frames = 0;
  double distance_to_source = kNaN, distance_to_target = kNaN;  // means over identity frames
  double nearer_source_fraction = kNaN;  // share of identity frames with d_s < d_t
  double min_margin = kNaN;              // min (d_t − d_s); > 0: all nearer the source
  int64_t identity_worst_frame = -1;     // the result frame of min_margin
  double reference_distance = kNaN;      // source reference ↔ target reference (how different the people are)

  bool source_colours = false;  // artefacts judged against both inputs (else the target's alone)
  int64_t artefacts_total = 0, artefacts_max = 0, artefacts_worst_frame = -1;
  double artefacts_per_frame = 0;  // mean over face frames
  int64_t uncovered_total = 0, uncovered_max = 0, uncovered_worst_frame = -1;
  double uncovered_per_frame = 0;

  double seam_visibility = kNaN;  // mean over face frames, levels
  double seam_visibility_max = kNaN;
  int64_t seam_worst_frame = -1;

  double flicker = kNaN;
  int64_t flicker_worst_frame = -1;
  double psnr_face = kNaN;                 // psnr_face_vs_target
  double psnr_background = kNaN;           // pooled over frames
  double psnr_background_min = kNaN;       // worst frame
  int64_t psnr_background_worst_frame = -1;

  ParseFigures parse;  // available only with a source (note says why not)
};

nlohmann::json to_json(const QualityReport& r);

class QualityMeter {
 public:
  // net: nullable (no identity figures); must outlive the meter.
  explicit QualityMeter(const QualityOptions& options = {}, const FaceDescriptorNet* net = nullptr);

  // The inputs' faces: colours always (where mask is given), a reference
  // descriptor when `reference` (and landmarks and a net are given).
  void add_source_face(const FaceFrame& face, bool reference);
  void add_target_face(const FaceFrame& face, bool reference);
  // A reference descriptor known already (e.g. a prepared target's, cached):
  // counted as one more reference face.
  void add_source_reference(const FaceDescriptor& d) { source_refs_.push_back(d); }
  void add_target_reference(const FaceDescriptor& d) { target_refs_.push_back(d); }
  // Result frame (CV_8UC3, the target's size) composited into `target`.
  void add_result(const cv::Mat& result, const FaceFrame& target);

  QualityReport finish() const;

  // For people (eval --debug): the result with, against the references so
  // far, artefact pixels magenta, uncovered pixels cyan, the seam edge from
  // dark to bright red by its step (bright: ≥ 50 levels), the face mask green
  // and the face zone blue.
  cv::Mat draw(const cv::Mat& result, const FaceFrame& target) const;
  const QualityOptions& options() const { return o_; }

  // Pieces, exposed for tests and other callers (pure).
  static int64_t count_uncovered(const cv::Mat& result, const cv::Mat& target, const cv::Mat& mask);
  // The face mask less the eyes and inner lips (see "uncovered"); the mask as it is without landmarks.
  static cv::Mat hole_zone(const cv::Mat& mask, const std::optional<std::array<cv::Point2f, 68>>& landmarks);
  double seam_visibility(const cv::Mat& result, const cv::Mat& target, const cv::Mat& zone) const;
  static cv::Mat face_zone(const cv::Mat& mask, const std::optional<std::array<cv::Point2f, 68>>& landmarks);

 private:
  struct Colours {
    std::vector<double> count;  // colour_bins³
    double pixels = 0;
  };
  struct ResultFrame {
    int64_t index = 0;
    std::vector<std::pair<uint32_t, uint32_t>> bins;  // (bin, pixels), face pixels of the result
    int64_t uncovered = 0;
    double seam = 0;
    std::optional<FaceDescriptor> descriptor;
  };
  double seam_visibility(const cv::Mat& result, const cv::Mat& target, const cv::Mat& zone, cv::Mat* edge_step) const;
  void add_colours(Colours& c, const cv::Mat& image, const cv::Mat& mask) const;
  std::vector<uint8_t> present(const Colours& c) const;  // thresholded, dilated by one bin

  QualityOptions o_;
  const FaceDescriptorNet* net_;
  Colours source_, target_;
  std::vector<FaceDescriptor> source_refs_, target_refs_;
  std::vector<ResultFrame> results_;
  FaceFlickerMeter flicker_;
  int64_t frames_ = 0, face_frames_ = 0;
  double psnr_face_sum_ = 0;
  double bg_sq_ = 0, bg_n_ = 0, bg_min_ = std::numeric_limits<double>::infinity();
  int64_t bg_worst_ = -1;
};

// `count` indices spread evenly over the tracked frames (all of them when fewer).
std::vector<size_t> reference_frames(const Track& track, int count);

// The face region of tracked frame t: region_mask("face") rasterised at the
// track's projected vertices (seam_mask), CV_8U 0/255 of `size`.
cv::Mat face_region_mask(const FaceModel& model, const Track& track, size_t t, cv::Size size);

// An input clip: its video, its track, and its frames when already decoded
// (nullptr: decoded from `video` as the evaluation streams).
struct QualityClip {
  std::string video;
  const Track* track = nullptr;
  const std::vector<Frame>* frames = nullptr;
  std::optional<FaceDescriptor> reference;  // known reference descriptor: reference_frames() not described
};

// A clip's reference descriptor: mean_descriptor of reference_frames(track,
// count); nullopt when no frame is tracked. ~count descriptor passes.
std::optional<FaceDescriptor> reference_descriptor(const QualityClip& clip, const FaceDescriptorNet& net, int count = 10);

// The whole report of a result video against its target (and source, when
// given: identity, the source's face colours and the parse figures). Every source and target
// face colours the references; reference_frames() of each clip give its mean
// descriptor. Result frame k is target frame k, or result_to_target[k] when a
// map is given (retime target→source: RetimeMap::map; needs target.frames).
QualityReport evaluate_result(const std::string& result_video, const QualityClip& target, const QualityClip* source,
                              const FaceModel& model, const FaceDescriptorNet* net, const QualityOptions& options = {},
                              const std::vector<int>* result_to_target = nullptr);

}  // namespace facebooth
