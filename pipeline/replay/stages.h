// replay()'s stages, in the order of the paper's Fig. 2, and the plain values
// that pass between them. replay.cpp calls them one after another; each lives
// in its own file here. T below is the number of output frames (frame pairs),
// V the model's vertex count.
//
//   stage                 input                     reach          file
//   retime_clips          both tracks               whole clip     retime_stage.cpp   (Eq. 6, DTW)
//   face_region           options, target frame 0   once           face_region.cpp    (§5 masks, the core)
//   VertexSampler         one frame pair            one frame      vertex_samples.cpp (Eq. 5 align, per-vertex samples)
//   sample_vertices       all pairs, streamed       one frame each vertex_samples.cpp (the align pass, two threads)
//   colour_in_time        VertexSamples             whole clip     colour_stage.cpp   (occluders and gains held in time)
//   cut_seam              SeamProblem               whole clip     seam_stage.cpp     (§6, Eq. 7–8 graph cut)
//   membranes             one frame's seam          one frame,     membrane_stage.cpp (§6 MVC membrane)
//                                                   then in time
//   FrameCompositor       one frame pair            one frame      blend_pass.cpp     (§6 blend)
//   OutputWriter          composites, in order      one frame      output_writer.cpp  (held frames, figures, encode)
//   ReplayDebug           what the stages show      one frame      debug_observer.cpp (debug PNGs)
//
// The stages marked "one frame" take one frame (pair) at a time and keep no
// state across frames beyond their own value's slot, so frames can flow
// through them as they arrive; "whole clip" stages need every frame's values
// first (the DTW aligns both whole sequences; the graph cut has temporal
// edges across all frames; the in-time smoothings are Gaussians over frames).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <future>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/align/align.h"
#include "pipeline/blend/blend.h"
#include "pipeline/blend/face_flicker.h"
#include "pipeline/colour/colour.h"
#include "pipeline/common/progress.h"
#include "pipeline/media/media.h"
#include "pipeline/parse/parse.h"
#include "pipeline/replay/frame_stream.h"
#include "pipeline/replay/replay.h"
#include "pipeline/seam/seam.h"

namespace facebooth {


// ---------------------------------------------------------------------------
// The two clips, streamed (frame_stream.h): one frame of each held, decoded
// on a second thread ahead of the pass that uses it.

// Both files are opened and their first frames decoded (the target's gives
// the output's size) on a second thread from construction on, so that the
// decoders' start overlaps the retime.
class ClipStreams {
 public:
  ClipStreams(const TrackedClip& source, const TrackedClip& target);
  ~ClipStreams();
  // The target's frame size (waits for the opening); Error naming the target
  // for an odd size (H.264 4:2:0). decode_wait_seconds gains the wait.
  cv::Size output_size();
  FrameCursor source, target;
  double decode_wait_seconds = 0;

 private:
  std::string target_video_;
  std::future<cv::Size> opened_;  // after the cursors: destroyed (waited for) before them
};

// ---------------------------------------------------------------------------
// Retime (Eq. 6). Whole clip.

// One output frame: the source frame and the target frame composited into it.
struct Pairing {
  int source = 0, target = 0;
};

// The retime's result as the output's frame pairs. Size: T pairs, plus two
// clips' frame times and one float a frame of each clip for the Fig. 4 plot.
struct RetimedPairs {
  RetimeMap retime;                 // the DTW's map (retime.h)
  std::vector<Pairing> pairs;       // T: one per output frame, in output order (non-decreasing in both clips)
  ClipTiming source_time, target_time;
  RetimeDirection direction = RetimeDirection::SourceToTarget;
  std::vector<float> source_lip, target_lip;  // lower-lip signal per clip frame (Fig. 4), for the debug plot
  // The output has the driving clip's frames at its times: the target's
  // (source->target, off) or the source's (target->source).
  const ClipTiming& output_time() const {
    return direction == RetimeDirection::TargetToSource ? source_time : target_time;
  }
  std::vector<std::pair<int, int>> frame_pairs() const;  // pairs as (source, target), for PairPrefetcher
};

// Eq. 6 on both tracks' inner-lip loops, on each clip's own frame times.
RetimedPairs retime_clips(const TrackedClip& source, const TrackedClip& target, RetimeDirection direction,
                          const FaceModel& model);

// Both faces tracked in this pair's frames (else the output frame is the target's unchanged).
bool both_tracked(const TrackedClip& source, const TrackedClip& target, const Pairing& p);

// The composite stays this many pixels inside what the aligned source covers.
constexpr int kValidMargin = 2;
// Distance between the eye centres (68-point landmarks 36–41, 42–47), pixels.
double inter_ocular(const FaceState& face);

// ---------------------------------------------------------------------------
// Face region (§5: the mask on the mesh). Once per replay.

// Which vertices are replaced, and which the seam may not move. Size: a few
// V-sized vectors.
struct FaceRegion {
  std::vector<uint8_t> mask;      // V: 1 = in the region to replace (closed)
  std::vector<int32_t> boundary;  // the mask's outline vertices: always the target's
  std::vector<int32_t> core;      // sorted: always the source's, every frame
  std::vector<uint8_t> inner;     // V: where a frame's own features may join the core (mask less its outline's one-ring)
  bool frame_features = false;    // mask "face": each frame adds the target's and the source's own features to the core
};

// Options' mask ("face" | "eyes" | "eyes-nose" | "mouth" | painted.png); a
// painted mask is checked (PNG signature, IEND, size = `size`, covers the
// face) and read on the target's first tracked frame. Error naming the PNG.
FaceRegion face_region(const ReplayOptions& options, const FaceModel& model, const TrackedClip& target, cv::Size size);

// ---------------------------------------------------------------------------
// Face parse (parse.h): what each pixel of both faces is. A model per clip,
// made once from 8 of its first 90 tracked frames; then each frame parsed on its own.

struct ParseModels {
  ParseModel source, target;
  // At 32 px an eye distance (hair and hands are areas), a target with
  // glasses at 64 (its rims are a few pixels wide).
  ParseOptions source_options, target_options;
};
// Both clips' models, on two threads (each decodes its clip up to its last pick).
ParseModels build_parse_models(const TrackedClip& source, const TrackedClip& target, const FaceModel& model);
// The target's half of it: `options` gets its resolution (32, or 64 with glasses).
ParseModel target_parse_model(const TrackedClip& target, const FaceModel& model, ParseOptions& options);
constexpr int kParseModelFrames = 8;  // frames a clip's parse model is made from
// The aligned source (before its gain) parsed with the source's model: labels
// in the target frame, where it is composited; vertex_labels at its vertices.
FaceParse parse_aligned_source(const ParseModels& models, const Topology& topology, const AlignedFrame& aligned);
// The target frame parsed with the target's model.
FaceParse parse_target(const ParseModels& models, const Topology& topology, const cv::Mat& frame,
                       const AlignedFrame& aligned, const std::array<cv::Point2f, 68>& landmarks);
// What of the source stays out and of the target in front: parse.h's
// eye_line, foreign_mask, brow_guard, overlay_target_front.

// ---------------------------------------------------------------------------
// Align pass (Eq. 5) and per-vertex samples. One frame pair at a time.

// Aligns a pair's source frame onto its target frame's pose (align_frame with
// the two faces' cover scale). Stateless: safe from several threads.
class PairAligner {
 public:
  PairAligner(const TrackedClip& source, const TrackedClip& target, const FaceModel& model, cv::Size size);
  // align_frame() of the pair, then show_folded_vertices().
  AlignedFrame align(const Pairing& p, const cv::Mat& source_image) const;
  double cover_scale() const { return options_.cover_scale; }
  cv::Size size() const { return size_; }

 private:
  const TrackedClip& source_;
  const TrackedClip& target_;
  const FaceModel& model_;
  cv::Size size_;
  AlignOptions options_;
};

// The first alignment's pixels, kept for the blend pass: what align_frame()
// drew, as runs — per row of its bounding box, the spans where coverage is
// 255, and those spans' pixels (3 bytes a drawn pixel; 0.36 MB a 720p frame,
// where the whole box of image and coverage took 0.56 MB).
struct KeptAligned {
  cv::Rect box;                              // the drawn pixels' bounding box; empty: not kept
  std::vector<std::array<int32_t, 3>> runs;  // (row in box, first column in box, length)
  std::vector<cv::Vec3b> pixels;             // the runs' pixels, run after run
  bool empty() const { return box.area() == 0; }
  size_t bytes() const;
};
KeptAligned keep_aligned(const AlignedFrame& aligned);
// The bounding box of what align_frame() drew (coverage 255), frame coordinates; empty if nothing.
cv::Rect drawn_box(const AlignedFrame& aligned);
// The AlignedFrame again (image, coverage, box; xy and visible as given);
// source_xy stays empty. Drawn into `window` of the frame (image, coverage
// and box in its coordinates, xy shifted into them); Error if the kept box
// does not lie inside it.
AlignedFrame restore_aligned(const KeptAligned& kept, const cv::Rect& window, const Eigen::Matrix2Xf& xy,
                             const std::vector<uint8_t>& visible);

// The part of the target frame one pair's composite reads and writes: what
// the aligned source drew (`drawn`, frame coordinates) grown by an eye
// distance (`iod_px`, the target's: inter_ocular) and 16 px (the strands'
// paint, the target's brows painted over, the feather), and the footprints
// of both parses of the pair (the aligned source's, the target's:
// parse_footprint), within the frame. The pair
// composited in this window, pasted back, is the frame's composite: outside
// it the output is the target's, and every parse reads the same pixels.
cv::Rect composite_window(const cv::Rect& drawn, const Eigen::Matrix2Xf& xy, const std::vector<uint8_t>& visible,
                          const std::array<cv::Point2f, 68>& target_landmarks, double iod_px, const Topology& topology,
                          const ParseModels* parse, cv::Size frame);
// An aligned frame cut to `window` (frame coordinates): image and coverage
// copied, box and target_xy moved into the window's (source_xy is the
// source frame's and stays).
AlignedFrame crop_aligned(const AlignedFrame& aligned, const cv::Rect& window);

// One output frame's samples of the aligned source and the target at the
// vertices. Size: about 60 bytes a vertex (V colours twice, xy, flags, gains).
// A pair where either face is untracked has zero colours, no active vertex,
// unit gains and empty xy / visible / trusted / occluded.
struct FrameSamples {
  std::vector<cv::Vec3f> source, target;  // V: robust patch colours (medians over valid pixels); source before the gain
  std::vector<uint8_t> active;            // V: takes part in the seam (in the mask, visible, valid in both)
  std::vector<int32_t> source_hard;       // sorted: the region's core plus this frame's own features
  GainField gain;                         // V: the colour transfer's gains (unit where colour is off)
  Eigen::Matrix2Xf xy;                    // 2 × V: the vertices in the target frame, pixels
  std::vector<uint8_t> visible;           // V
  std::vector<uint8_t> trusted;           // V: both faces show skin here: the membrane may use this seam difference
  std::vector<uint8_t> occluded;          // V: the source's face covered from outside (its hair): stays the target's
  int foreign = 0;                        // vertices the source's parse calls hair, occluder or background
  int filled = 0;                         // 1: the source's hair down a cheek was painted over (parse.h fill_strands)
};

// Samples one frame pair: aligns it, reads the per-vertex colours, finds the
// source's occluders and this frame's features, fits the colour gains.
// Takes one pair at a time; keeps nothing across pairs (thread-safe for
// distinct GainSolvers).
class VertexSampler {
 public:
  // parse: the clips' parse models (null: no parse, the source's occluders
  // found from its skin colour alone).
  VertexSampler(const TrackedClip& source, const TrackedClip& target, const FaceModel& model, const FaceRegion& region,
                const PairAligner& aligner, ColourMode colour, const ParseModels* parse);
  // A pair with both faces tracked. `aligned` receives its alignment (for
  // keeping); `align_seconds` gains the time align_frame() took.
  FrameSamples sample(const Pairing& p, const FramePair& frames, GainSolver& fit_gain, AlignedFrame& aligned,
                      double& align_seconds) const;
  // A pair not sampled (a face untracked, or the classic swap: no seam).
  FrameSamples unsampled() const;
  size_t vertex_count() const { return skin_.size(); }
  const Topology& topology() const { return model_.topology(); }

 private:
  std::vector<int32_t> frame_core(const FrameSamples& s, const Pairing& p, const cv::Mat& target_image,
                                  const std::vector<int32_t>& source_features) const;
  // strands: what fill_strands() left of the hanging strands (still foreign; empty: none).
  void add_foreign(FrameSamples& s, const AlignedFrame& a, const FaceParse& source_parse,
                   const std::vector<int32_t>& guarded, const cv::Mat& strands) const;
  const TrackedClip& source_;
  const TrackedClip& target_;
  const FaceModel& model_;
  const FaceRegion& region_;
  const PairAligner& aligner_;
  ColourMode colour_;
  const ParseModels* parse_;
  std::vector<uint8_t> skin_;              // V: the model's skin vertices
  std::vector<int32_t> features_;          // never taken for an occluder, even dark
  std::vector<std::array<int32_t, 2>> edges_;  // the mesh's edges
};

// The align pass's result. Size: T × FrameSamples, plus the kept alignments
// (at most ReplayOptions::keep_aligned_bytes).
struct VertexSamples {
  std::vector<FrameSamples> frames;  // T
  std::vector<KeptAligned> kept;     // T: the alignments kept for the blend pass (empty: align again)
  size_t kept_bytes = 0, kept_frames = 0;
  double align_seconds = 0;          // summed over both threads
  double decode_wait_seconds = 0;    // this thread's waits for decoded frames
};

// The align pass: every pair with want[k] sampled (the rest unsampled), on
// this thread and a helper, frames taken from the decoding thread as they
// come (each pair is independent); alignments kept while they fit in
// `keep_bytes`. `on_progress(fraction)` from this thread only.
VertexSamples sample_vertices(const VertexSampler& sampler, const RetimedPairs& pairs, FrameCursor& source_frames,
                              FrameCursor& target_frames, const std::vector<uint8_t>& want, size_t keep_bytes,
                              const std::function<void(double)>& on_progress);

// ---------------------------------------------------------------------------
// Colour in time, and the seam problem (§6, Eq. 7–8). Whole clip.

// Holds the occluder flags in time (a majority over ±3 frames) and takes the
// occluded vertices out of the seam; smooths the gains in time (ColourMode
// Auto); then moves each frame's colours, active flags and hard lists into
// the seam problem, the source's colours with their gains applied. What is
// left in `samples` (gains, xy, visible, trusted) is the blend's.
SeamProblem colour_in_time(VertexSamples& samples, const FaceRegion& region, const FaceModel& model,
                           ColourMode colour, bool temporal);

// The labels per method: the graph cut (Seam, FrameSeam: the problem's
// `temporal` says which), the mask boundary (MaskSeam), none (Classic: every
// vertex the target's, unused).
SeamLabels cut_seam(const SeamProblem& problem, BlendMethod method);

// ---------------------------------------------------------------------------
// Membrane (§6). One frame at a time, then smoothed in time on the mesh.

// The membrane's values at the vertices, per frame. Size: T × V colours.
struct Membranes {
  std::vector<VertexMembrane> frames;  // T; empty for an untracked pair
};
// How the membrane is made for these replay options: their kind, and with
// the colour transfer on (ColourMode::Auto: the gain has matched the new
// face's colour over all of its skin) the seam's colour kept to the seam
// (BlendOptions::seam_chroma_reach = kSeamChromaReach) while its brightness
// spreads over the face.
constexpr double kSeamChromaReach = 0.15;
BlendOptions membrane_options(MembraneKind kind, ColourMode colour);
Membranes membranes(const SeamProblem& problem, const SeamLabels& labels, const VertexSamples& samples,
                    const Topology& topology, const std::vector<uint8_t>& tracked, const BlendOptions& options);
// One frame's membrane before the smoothing (empty for an untracked pair).
VertexMembrane frame_membrane(const SeamProblem& problem, const std::vector<uint8_t>& labels,
                              const FrameSamples& samples, const Topology& topology, size_t k,
                              const BlendOptions& options);
constexpr double kMembraneSigma = 8.0;  // σ (frames) of the membrane's smoothing in time on the mesh
constexpr int kOccluderReach = 3;       // the occluder flags' majority over ±this many frames

// ---------------------------------------------------------------------------
// Debug observer: the stages say what they made, it draws the PNGs asked for.

class ReplayDebug {
 public:
  // dir empty: draws nothing. frames empty: six evenly spaced of `frame_count`.
  ReplayDebug(std::string dir, std::vector<int> frames, size_t frame_count);
  bool drawn(size_t k) const;  // output frame k's PNGs are wanted
  void retime(const RetimedPairs& pairs) const;  // retime.png (Fig. 4)
  // One composited frame's pieces (for the seam, aligned, pasted,
  // seam_source, membrane, valid, colour and result PNGs).
  struct FrameView {
    size_t k = 0;
    const cv::Mat* target = nullptr;
    const cv::Mat* source = nullptr;
    const AlignedFrame* aligned = nullptr;
    const BlendInput* input = nullptr;
    const BlendOutput* output = nullptr;
    const std::vector<uint8_t>* active = nullptr;
    const std::vector<uint8_t>* labels = nullptr;
    const std::vector<int32_t>* hard = nullptr;
    const std::vector<uint8_t>* occluded = nullptr;  // held in time: these vertices stay the target's
    const std::vector<uint8_t>* mask = nullptr;
    const GainField* gain = nullptr;  // null: colour off
    const std::array<cv::Point2f, 68>* source_landmarks = nullptr;
    const FaceParse* source_parse = nullptr;  // of the aligned source; null: no parse
    const FaceParse* target_parse = nullptr;
  };
  void composite(const FrameView& c, const Topology& topology, const std::vector<uint8_t>& skin) const;

 private:
  void write(const std::string& name, const cv::Mat& image) const;
  std::string dir_;
  std::vector<int> frames_;
  size_t every_ = 1;
};

// ---------------------------------------------------------------------------
// Blend pass (§6). One frame pair at a time.

// One output frame composited, not yet written.
struct Composite {
  cv::Mat out, target, region;  // the result, the target frame, the composited pixels (CV_8U)
  int64_t uncovered = 0;        // composited pixels the aligned source did not cover (must be 0)
  int64_t source_foreign = 0;   // pixels of the region the source's parse kept out (its hair, occluders, background)
  int64_t strands_filled = 0;   // pixels of the source's hair down a cheek painted over from its skin
  int64_t target_front = 0;     // pixels of the target's glasses, hands and hair put back over the new face
  int64_t target_brows_erased = 0;  // pixels of the target's brows beside the new face, painted over
  int64_t target_eyes_erased = 0;   // pixels of the target's lashes and liner past the new eyes, painted over
  int64_t target_brows_kept = 0;    // pixels of the target's brows put back where the source's lie under its fringe
  int64_t target_beard = 0;         // pixels of the target's beard put back over the new face
  // Fault figures (when the clips were parsed): the source's hair, occluders
  // and background inside the composited region; the target's rims and
  // occluders kept (quality.h occluder_kept: share, worse side; NaN: none).
  int64_t foreign_composited = 0;
  int64_t occluder_pixels = 0;
  double occluder_kept = std::numeric_limits<double>::quiet_NaN();
  double occluder_worst_side = std::numeric_limits<double>::quiet_NaN();
  double align_s = 0, blend_s = 0;
};

// Composites one frame pair: its kept alignment restored (or the pair
// aligned again), the colour gains applied, the seam's region blended with
// the membrane; the classic swap for Method::Classic. Each call uses only its
// own frame's slots (thread-safe across distinct k).
class FrameCompositor {
 public:
  FrameCompositor(const TrackedClip& source, const TrackedClip& target, const FaceModel& model,
                  const ReplayOptions& options, const RetimedPairs& pairs, const PairAligner& aligner,
                  const FaceRegion& region, const SeamProblem& problem, const SeamLabels& labels,
                  VertexSamples& samples, const Membranes& membranes, const ReplayDebug& debug,
                  const ParseModels* parse);
  Composite composite(const FramePair& frames) const;
  // Pair k needs its source frame decoded for the blend (no kept alignment, a debug frame, the classic swap).
  bool needs_source(size_t k) const;

 private:
  Composite classic(const FramePair& frames, const Pairing& p) const;
  void seam_blend(const FramePair& frames, const Pairing& p, Composite& r) const;
  const TrackedClip& source_;
  const TrackedClip& target_;
  const Topology& topology_;
  const ReplayOptions& options_;
  const RetimedPairs& pairs_;
  const PairAligner& aligner_;
  const FaceRegion& region_;
  const SeamProblem& problem_;
  const SeamLabels& labels_;
  VertexSamples& samples_;  // its kept alignments are released as they are used
  const Membranes& membranes_;
  const ReplayDebug& debug_;
  const ParseModels* parse_;
  std::vector<uint8_t> skin_;
};

// Takes the composites in output order: holds the composite over a target
// frame that repeats the one before it, measures (PSNR for a take into
// itself, the temporal flicker when asked), encodes, says progress. Owns the
// encoder: the output appears (renamed into place) only at finish(); a
// writer destroyed before it leaves no output.
class OutputWriter {
 public:
  OutputWriter(const std::string& output, cv::Size size, const VideoWriterOptions& video, const TrackedClip& source,
               const TrackedClip& target, const ReplayOptions& options, const RetimedPairs& pairs,
               const std::vector<uint8_t>& tracked);
  ~OutputWriter();
  void write(size_t k, Composite& c);  // frame k (k = 0, 1, … in turn)
  // Closes the file; the pass's figures and times into `result`.
  void finish(ReplayResult& result);
  double align_seconds = 0, blend_seconds = 0, encode_seconds = 0, flicker_seconds = 0;

 private:
  bool hold(size_t k, Composite& c);
  cv::Rect face_box(size_t target_frame) const;
  Progress progress_;
  VideoWriter writer_;
  const TrackedClip& target_;
  const ReplayOptions& options_;
  const RetimedPairs& pairs_;
  const std::vector<uint8_t>& tracked_;
  cv::Size size_;
  bool self_ = false;  // the source is the target's own file
  FaceFlickerMeter flicker_;  // streamed, on the composited face's crop: no output frame is kept
  double psnr_sum_ = 0;
  int psnr_n_ = 0;
  int64_t uncovered_ = 0;
  int64_t source_foreign_ = 0, strands_filled_ = 0, target_front_ = 0, target_brows_erased_ = 0, target_eyes_erased_ = 0, target_brows_kept_ = 0, target_beard_ = 0;
  // The fault figures over the written frames, and where each is worst.
  int64_t foreign_composited_ = 0, foreign_worst_ = 0;
  int64_t foreign_worst_frame_ = -1;
  double occluder_kept_sum_ = 0, occluder_worst_side_ = 1;
  int64_t occluder_frames_ = 0, occluder_worst_frame_ = -1;
  void add_figures(size_t k, const Composite& c);
  // The last frame composited, for a target frame that repeats it.
  cv::Mat held_target_, held_out_, held_region_;
  int64_t held_ = 0;
};

// The encoder's options: the output clip's timing, crf, and its sound (the
// target's or the source's, from the output's first frame on, on the audio's own clock).
VideoWriterOptions output_options(const ReplayOptions& options, const RetimedPairs& pairs, const TrackedClip& source,
                                  const TrackedClip& target);

// The blend pass: every pair composited on this thread and a helper, frames
// taken from the decoding thread as they come, written in order by `out`
// (at most six frames apart). Returns this thread's waits for decoded frames.
double blend_pass(const FrameCompositor& compositor, OutputWriter& out, const RetimedPairs& pairs,
                  FrameCursor& source_frames, FrameCursor& target_frames);

}  // namespace facebooth
