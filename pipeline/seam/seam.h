// facebooth seam: the optimal spatio-temporal seam on the face mesh (Dale et
// al. 2011, §6 "Optimal Seam Finding", Eq. 7–8; NOTES.md fixes the typos).
//
// Takes: a SeamProblem — per frame t and mesh vertex i the colours of the
//   ALIGNED source and of the target sampled at the vertex's projected
//   position, which vertices take part (inside the mask and visible), the
//   mesh's spatial edges, and the hard labels (mask boundary → target, a small
//   core → source).
// Guarantees:
//   - solve_seam(): the exact minimum s–t cut (dlib's Boykov–Kolmogorov
//     min_cut) of the graph whose nodes are the free vertex-frames, with
//     capacities (costs of cutting):
//       spatial  (i, j, t), ≥ 1 endpoint active:  W_s = ‖S_i − T_i‖ + ‖S_j − T_j‖    (Eq. 7)
//       temporal (i, t)–(i, t+1), both active:   λ (1/(‖S_i,t − S_i,t+1‖ + ε)
//                                                 + 1/(‖T_i,t − T_i,t+1‖ + ε))    (Eq. 8)
//     λ = Σ W_s / Σ (W_t with λ = 1) over those same edges unless given.
//     Fixed vertex-frames are merged into the terminals (no infinite
//     capacities): inactive ones and target_hard → target; source_hard
//     (active ones only) → source. Hard labels are always honoured. Ties
//     between equal-cost cuts go to target (the smallest optimal source region).
//     The labels are the exact optimum: a frame's source region may have
//     several components (held to the core through time) or holes;
//     seam_loops() returns them all.
//   - The source REGION of a frame is the union of the triangles whose three
//     vertices are source-labelled (seam_mask draws it, seam_loops bounds it,
//     the blend stage composites it).
//   - Metrics of `facebooth eval`: seam_colour_difference(), label_change_rate().
// Cost: one graph whose nodes are the free vertex-frames (active, not hard),
//   built and cut in one call; peak memory ≈ 300 bytes a vertex-frame with the
//   problem itself (47 MB for 300 × 469). bench_seam, CPU time on one core:
//   300 frames × 469 vertices 0.14 s (per-frame, no temporal edges: 0.04 s);
//   × 2025 vertices 2.5 s (0.5 s per-frame): BK's augmenting paths grow long
//   along the temporal chains. seam_loops / seam_mask: O(triangles) a frame.
// Errors: facebooth::Error "seam problem: <problem>" for inconsistent sizes,
//   indices out of range, or a vertex hard-labelled both source and target.
// Thread-safety: every function is pure; call concurrently on different data.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/model/model.h"

namespace facebooth {

// Unique undirected mesh edges (i < j) of the triangles, sorted.
std::vector<std::array<int32_t, 2>> mesh_edges(const Topology& topology);

struct SeamProblem {
  int vertex_count = 0;                       // K
  std::vector<std::array<int32_t, 2>> edges;  // spatial edges (mesh_edges); duplicates are merged
  // T × K colours (BGR as float, 0..255) at the projected vertex positions of
  // frame t in the aligned source image and in the target image.
  std::vector<std::vector<cv::Vec3f>> source, target;
  // T × K: 1 = the vertex takes part (inside the mask and visible in frame t);
  // 0 = outside, always target.
  std::vector<std::vector<uint8_t>> active;
  std::vector<int32_t> target_hard;              // target in every frame (the mask's boundary loop)
  // The core: one list a frame (T lists), one list for all frames, or none.
  std::vector<std::vector<int32_t>> source_hard;
  bool temporal = true;  // false = comparator (b): each frame cut on its own
  // ε inside each inverse of Eq. 8, in 8-bit colour units: about the noise
  // floor of ‖ΔI‖ between two frames of compressed video (σ ≈ 1–1.5 per
  // channel → ‖ΔI‖ ≈ 2.5σ ≈ 3), so changes below the noise do not make an
  // edge look more "static" than noise allows, and a still vertex weighs at
  // most 2/ε instead of dominating Σ W_t (and so λ).
  double epsilon = 3.0;
  double lambda = 0;  // > 0: use this λ; 0: the paper's ratio Σ W_s / Σ W_t(λ = 1)
  // K labels (1 = source) or empty: frame 0's labels are fixed to these (a
  // sliding window's last fixed frame: its temporal edges to frame 1 then
  // pull frame 1 towards them; its own spatial edges are a constant).
  std::vector<uint8_t> first_frame_labels;
};

struct SeamLabels {
  std::vector<std::vector<uint8_t>> source;  // T × K, 1 = take from the source
  double lambda = 0;    // λ applied to the temporal edges (0 when there are none)
  double cut_cost = 0;  // Σ of the capacities of the edges joining a source and a target vertex-frame
};

SeamLabels solve_seam(const SeamProblem& problem);  // Eq. 7–8 + s–t min-cut
// Comparator (a): the mask itself — every active vertex that is not
// target_hard is source (source_hard ones too). lambda and cut_cost are
// measured with the same weights as solve_seam.
SeamLabels mask_seam(const SeamProblem& problem);

// The seam over a sliding window of frames (a take while it records):
// frames are pushed one at a time; once more than `window` frames after the
// last fixed one are held, they are cut (solve_seam) with the last fixed frame as the
// problem's frame 0 (first_frame_labels: the temporal edges reach back into
// the fixed part) and the first `step` of them are fixed — never changed
// again. finish() cuts what is left and fixes it. λ is each cut's own ratio
// over its frames (the fixed one included) unless the shape gives one. A clip
// of at most `window` frames is cut once, whole: solve_seam()'s labels.
// temporal = false (comparator b): every frame is fixed as it comes.
// Size: window + 2 frames of the problem. Cost: a cut of window + 2 frames
// every `step` frames (about window / step times solve_seam's work per frame).
class SlidingSeam {
 public:
  // shape: vertex_count, edges, target_hard, temporal, epsilon, lambda (its
  // per-frame vectors are ignored). 1 ≤ step ≤ window.
  SlidingSeam(const SeamProblem& shape, int window, int step);
  // Frame pushed(): its colours, active flags and core (source_hard). True
  // when a cut ran (fixed() moved on). may_cut = false holds the frame
  // without cutting (the last frames of a clip, cut together by finish()).
  bool push(std::vector<cv::Vec3f> source, std::vector<cv::Vec3f> target, std::vector<uint8_t> active,
            std::vector<int32_t> source_hard, bool may_cut = true);
  void finish();
  size_t pushed() const { return first_ + frames_.size(); }
  size_t fixed() const { return fixed_; }
  // Frame t's labels, t in [held_from(), pushed()): fixed (t < fixed()), or
  // the latest cut's (tentative; empty before a cut reached it). The frames
  // the latest cut fixed are all held until the next cut.
  const std::vector<uint8_t>& labels(size_t t) const { return frames_[t - first_].labels; }
  size_t held_from() const { return first_; }
  double lambda() const { return lambda_; }  // the latest cut's λ
  int cuts() const { return cuts_; }

 private:
  struct Frame {
    std::vector<cv::Vec3f> source, target;
    std::vector<uint8_t> active;
    std::vector<int32_t> hard;
    std::vector<uint8_t> labels;
  };
  void cut(size_t fix_until);
  SeamProblem shape_;
  size_t window_, step_;
  std::deque<Frame> frames_;  // frames first_ … pushed() − 1
  size_t first_ = 0, fixed_ = 0;
  double lambda_ = 0;
  int cuts_ = 0;
};

// The cost solve_seam minimises, of any labelling (T × K) of the problem;
// fixed vertex-frames count with their fixed label whatever `source` says.
// `lambda` (if given) receives the λ used.
double seam_cost(const SeamProblem& problem, const std::vector<std::vector<uint8_t>>& source, double* lambda = nullptr);

// The seam polygons ∂P of one frame: the boundary of its source region as
// closed vertex loops (no repeated closing vertex), each oriented as the
// triangles (region on the left when the triangles are counter-clockwise),
// traced so a vertex where the region pinches starts a new loop. Outer
// boundaries first (largest first), then holes (largest first); a hole is a
// loop whose far side does not reach the mesh's outer boundary.
std::vector<std::vector<int32_t>> seam_loops(const Topology& topology, const std::vector<uint8_t>& labels);

// CV_8U mask (0/255) of the source region's triangles at projected positions
// xy (2 × K pixels, pixel centres at integer coordinates), size `size`.
cv::Mat seam_mask(const Topology& topology, const Eigen::Matrix2Xf& xy, const std::vector<uint8_t>& labels,
                  cv::Size size);

// Mean ‖S − T‖ over the seam vertex-frames (source-labelled vertices with a
// target-labelled neighbour along an edge); NaN when no frame has a seam.
double seam_colour_difference(const SeamProblem& problem, const SeamLabels& labels);
// Mean over consecutive frame pairs of the fraction of vertices active in
// both whose label differs; 0 with fewer than two frames.
double label_change_rate(const SeamProblem& problem, const SeamLabels& labels);

// Bilinear BGR samples (as float) of an 8-bit 3-channel image at xy (2 × K);
// positions outside the image are clamped to its border.
std::vector<cv::Vec3f> sample_colours(const cv::Mat& bgr, const Eigen::Matrix2Xf& xy);

// A default core for source_hard: the vertices inside the convex hull of the
// brow, nose, eye and mouth landmarks (68-point 17–67), the brows lifted by
// a quarter of their distance to the eyes, in the mean face's model (x, y) — the features a replacement must bring across, brows
// included (a seam between brow and eye left the target's brows over the
// source's eyes: a different person's brows read as the wrong expression);
// forehead, cheeks and jaw are left to the seam — minus the boundary loop and
// its one-ring (so the core never touches target_hard).
std::vector<int32_t> default_core(const FaceModel& model);

// The per-frame addition to the core for a different person: the vertices
// (active, and in `allowed`) whose projected position lies inside the
// TARGET's own feature hull in that frame — its 68 landmarks 17–67, the brows
// lifted by half their distance to the eyes, as default_core. So the target's
// brows, eyes, nose and mouth are always under the source (two sets of brows,
// or the target's moustache beside the source's mouth, cannot happen).
// The same test on the SOURCE's frame (its vertices at their texture
// coordinates, AlignedFrame::source_xy, and its own landmarks) gives the
// vertices that carry the source's features, wherever the fit put them: a
// brow raised above the mesh's brow vertices is inside its landmarks' hull.
// `brow_lift` is how far the brows are lifted, in brow-to-eye distances
// (0.5 for the target; dlib's fit under-reads a strongly raised brow, by up
// to its own brow-to-eye distance, so the source's hull lifts them by 1).
// `more`: further points the hull takes in (the target's brow tops read from
// its pixels, align.h brow_tops).
std::vector<int32_t> target_feature_core(const Eigen::Matrix2Xf& xy, const std::vector<uint8_t>& allowed,
                                         const std::array<cv::Point2f, 68>& target_landmarks,
                                         float brow_lift = 0.5f, const std::vector<cv::Point2f>& more = {});

// The upper edge of each brow (landmarks 17–26, in order) found in the frame:
// from the landmark, along its side's eye-to-brow direction, the first point
// above the darkest sample (the brow) where the luminance is back half way to
// the forehead's (the brightest sample up to 1.6 brow-to-eye distances
// above the landmark), the profile averaged over 5 px across. dlib's fit
// under-reads a strongly raised brow by up to its brow-to-eye distance; this
// reads it from the pixels, for target_feature_core's `more`. A brow without
// contrast (< 12 levels), off the frame, or whose dark never ends or is
// thicker than 0.6 brow-to-eye distances (hair over a temple) keeps its
// landmark. `image`
// CV_8UC3. O(10 · brow-to-eye distance) samples.
std::array<cv::Point2f, 10> brow_tops(const cv::Mat& image, const std::array<cv::Point2f, 68>& landmarks);

// Something over the source's face that reaches in from outside it — hair
// across a forehead corner or a cheek, a hand at the jaw: the vertices that
// do not look like skin (`looks_like_skin`, colour.h skin_like()) and are
// connected to the mesh's boundary loop through such vertices, walking only
// over the model's skin vertices (`skin`) and the boundary loop with its
// one-ring, never over `features` (e.g. default_core: the brows — lifted —,
// eyes, nose and lips; empty = none). Dark features and a dark patch inside
// the face (a mole, a shadow) are not taken, nor a brow that hair touches; a
// beard that reaches the jaw line is. K flags; the caller keeps them on the
// target side.
std::vector<uint8_t> occluded_from_outside(const Topology& topology, const std::vector<uint8_t>& looks_like_skin,
                                           const std::vector<uint8_t>& skin,
                                           const std::vector<int32_t>& features = {});
// The same with the mesh's edges given (mesh_edges(topology), made once for
// frame after frame rather than sorted again for each).
std::vector<uint8_t> occluded_from_outside(const Topology& topology, const std::vector<std::array<int32_t, 2>>& edges,
                                           const std::vector<uint8_t>& looks_like_skin, const std::vector<uint8_t>& skin,
                                           const std::vector<int32_t>& features = {});

// Per-frame vertex flags held in time: flags[t][v] becomes 1 where more than
// half of the frames t−reach … t+reach that have flags (non-empty) set it.
// Frames without flags stay empty. O(frames × K × reach).
void majority_in_time(std::vector<std::vector<uint8_t>>& flags, int reach);

// Debug picture (the paper's Fig. 5) over a copy of `frame` (8-bit BGR): the
// source region tinted, the mask boundary (boundary of the active vertices'
// triangles) in blue, the seam loops in green, the core vertices as red dots.
cv::Mat draw_seam(const cv::Mat& frame, const Topology& topology, const Eigen::Matrix2Xf& xy,
                  const std::vector<uint8_t>& active, const std::vector<uint8_t>& labels,
                  const std::vector<int32_t>& core = {});

}  // namespace facebooth
