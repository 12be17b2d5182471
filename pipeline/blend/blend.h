// facebooth blend: mesh-centric gradient-domain compositing (Dale et al. 2011,
// §6 "Compositing", after Farbman et al. 2009), comparator (c) (the
// classic landmark face swap, `--method classic`), and the image metrics of
// `facebooth eval`.
//
// Takes (per frame): the face mesh projected into the target frame, the
// vertices' source/target labels from the seam stage and its closed seam
// loops, the aligned source (the source face rendered in the target pose) and
// the target frame.
// Guarantees:
//   - mean_value_coordinates(): Floater's mean-value coordinates (Hormann &
//     Floater 2006 form, signed angles), valid at any point of the plane that
//     is not on the boundary: Σλ = 1 and Σλ_k p_k = x (so linear functions are
//     reproduced exactly) inside convex, concave and non-star-shaped polygons
//     and regions with holes. On a vertex or an edge (within 1e-12 relative)
//     the exact interpolating weights come back (one 1, or the two linear ones).
//   - blend_frame(): d_k = I_T(p_k) − I_S(p_k) at the visible seam vertices
//     (BlendInput::seam_difference when given — robust patch medians —, else
//     each a 3×3 mean of bilinear samples at ±sample_step px, so a linear
//     colour field is sampled exactly and pixel noise is averaged); with
//     MembraneKind::Ratio (the default) d_k = L·ln((I_T + ε)/(I_S + ε)) and
//     every "S + r" below reads (S + ε)·exp(r/L) − ε (see MembraneKind).
//     Where BlendInput::seam_trusted marks a d_k untrusted (hair, a shadow:
//     not skin in one of the images), it is bridged linearly from the nearest
//     trusted ones along its loop before anything else. The d_k
//     are robust along the seam (a Hampel filter): a channel further than
//     max(10 levels, 3 robust σ) from the median of the 2·seam_median+1 values
//     around it on its loop takes that median, so one outlier vertex — hair,
//     an occluder, the mouth interior, a specular spot — cannot make a spike,
//     while smooth differences pass unchanged; then each channel is clamped to
//     within max(10, 3 robust σ) of its median over the whole seam (a run of
//     vertices on an occluder — the target's hair across the forehead — is
//     longer than the window). r(v) = Σ λ_k(v) d_k at every vertex of the region (MVC on the
//     projected seam polygon, computed per VERTEX, not per pixel), clamped per
//     channel to [min_k d_k, max_k d_k] (MVC weights go negative in concave
//     polygons; the membrane never exceeds what the seam differences
//     explain); with BlendOptions::seam_chroma_reach > 0, r's chroma part
//     (r less its luma-weighted mean) then fades with the vertex's distance
//     from the seam, exp(−(dist/reach)²), so only the seam's brightness
//     reaches the inside (the replay's gain has matched the colour there);
//     r interpolated barycentrically across each region triangle,
//     out = S + r (or the ratio form) composited into T with an inward feather: α = min(1,
//     dist/(feather_px + 1)) with dist the chessboard distance to the nearest
//     pixel outside the region (1 on its edge; the frame edge does not
//     count), so pixels outside `region` are the target's bit for bit. Never
//     clipped per channel: where S + r would pass 255 in a channel, the
//     corrected pixel is scaled down whole (all three by 255 / its largest),
//     so it keeps the corrected hue — shortening r instead gave a highlight
//     back the source's own hue, a pink patch with a hard edge on the chin
//     (vr_4 → d10: red at 255 kept the source's colour while the skin around
//     it took +29 green) —; where S + r would go below 0, r is shortened (the
//     same factor in all three: S's hue). The region is the union of the triangles whose three
//     vertices are source-labelled and visible (pixel centres at integer
//     coordinates), AND BlendInput::valid: no pixel the aligned source does
//     not cover is composited. Where S ≡ T the output is T exactly; where
//     S − T is linear in x, y the paper's membrane (seam_chroma_reach 0)
//     cancels it.
//   - classic_swap(): piecewise-affine warp of the source's 68 landmarks onto
//     the target's (Delaunay of the target points, cv::Subdiv2D), then
//     cv::seamlessClone(NORMAL_CLONE) inside their convex hull (kept ≥ 2 px off
//     the frame edge; the solve domain padded to DFT-friendly sides, see
//     classic_swap.cpp); outside the hull the target is returned untouched.
//   - psnr_inside(), temporal_flicker(), repeats_frame(): see each.
// Cost: blend_frame of 640×480 with the 469-vertex default mesh and a 60 k px
//   face ≈ 5 ms on one core of the (loaded) 2-core dev machine (bench/bench_blend);
//   MVC is O(seam vertices) per region vertex, the rest O(region pixels).
//   classic_swap ≈ 60 ms for a 280 px face (seamlessClone's DST solve
//   dominates). temporal_flicker: one DIS optical flow (medium preset: the
//   fast one is 3× quicker but biased by ~0.05 px) per frame pair, ≈ 60 ms
//   at 640×480 on the loaded dev machine.
// Errors: facebooth::Error "blend: <problem>" for wrong sizes, types, counts.
// Thread-safety: every function is pure; call concurrently on different data.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/align/align.h"
#include "pipeline/model/model.h"

namespace facebooth {

// --- mean-value coordinates ----------------------------------------------------

// λ(x) for one closed polygon p_0 … p_{m−1} (either winding, no repeated
// closing vertex), m ≥ 3. λ_k = w_k / Σw, w_k = (tan(α_{k−1}/2) + tan(α_k/2)) / ‖p_k − x‖,
// α_k the signed angle at x from p_k to p_{k+1}.
Eigen::VectorXd mean_value_coordinates(const Eigen::Vector2d& x, const std::vector<Eigen::Vector2d>& polygon);

// The same for a region bounded by several loops: loops[0] is the outer
// boundary, every other loop a hole inside it (windings are normalised
// here, any input winding is fine). The result holds the loops' weights one
// after the other, in input order; it sums to 1 over all loops.
Eigen::VectorXd mean_value_coordinates(const Eigen::Vector2d& x,
                                       const std::vector<std::vector<Eigen::Vector2d>>& loops);

// --- blending ----------------------------------------------------------------

// How the membrane corrects the source (see blend_frame()). Additive is the
// paper's (Farbman et al.): out = S + r. Ratio corrects brightness ratios
// instead: out = (S + ε)·exp(r / L) − ε, r interpolating L·ln((T + ε)/(S + ε)):
// a lighting difference is a factor, so a seam 40 levels brighter lifts dark
// brows, lashes and lips by a fraction of that, not by 40 — the features keep
// their contrast (and the face its identity) instead of washing out.
enum class MembraneKind { Additive, Ratio };
MembraneKind parse_membrane_kind(const std::string& s);  // "ratio" | "additive"
const char* to_string(MembraneKind k);
constexpr double kRatioEpsilon = 16;   // ε, 8-bit levels: keeps ratios of near-black pixels tame
constexpr double kRatioUnits = 128;    // L: a ratio membrane of 10 is ≈ 10 levels at mid-grey

// d_k for every vertex: T − S (additive) or L·ln((T + ε)/(S + ε)) (ratio), per channel.
std::vector<cv::Vec3f> seam_differences(const std::vector<cv::Vec3f>& target, const std::vector<cv::Vec3f>& source,
                                        MembraneKind kind);

struct BlendOptions {
  MembraneKind membrane = MembraneKind::Ratio;
  float feather_px = 2;    // inward ramp width of the composite (0 = hard edge)
  float sample_step = 1;   // seam colour = mean of 3×3 bilinear samples this far apart (0 = one sample)
  int seam_median = 3;     // outliers judged against ±this many neighbours along the seam loop (0 = off)
  // How far into the face the seam's colour (as against its brightness)
  // reaches, as a fraction of the region's size (√ of its outer loop's
  // area): r's chroma part — r less its luma-weighted mean — is weighted
  // exp(−(dist/reach)²) by a vertex's distance from the seam, so the new
  // face's inside keeps the gain's colour (fitted over all of its skin)
  // while the seam still matches exactly. 0 = the paper's membrane (and
  // the only colour correction where no gain came first).
  double seam_chroma_reach = 0;
};

struct BlendInput {
  const Topology* topology = nullptr;
  Eigen::Matrix2Xf xy;                 // 2 × K projected vertex positions, target-frame pixels
  std::vector<uint8_t> visible;        // K flags, vertex visible in this frame; empty = all visible
  std::vector<uint8_t> source_label;   // K flags, 1 = source-labelled (from the seam)
  // Closed vertex loops of the seam polygon ∂P(t), outer first, then holes;
  // empty = source_region_loops(topology, source_label ∧ visible). Invisible vertices
  // are skipped (the polygon runs straight past them); a loop left with < 3
  // vertices is dropped.
  std::vector<std::vector<int32_t>> seam_loops;
  // CV_8UC3 BGR, target size; must be valid within 1 px of every seam vertex
  // and inside the region (the seam lies inside the rendered source face).
  cv::Mat aligned_source;
  cv::Mat target;                      // CV_8UC3 BGR target frame
  // CV_8U: pixels the aligned source is valid at (align's valid_source(): its
  // coverage less a margin); the composite region never leaves it. Empty =
  // valid everywhere.
  cv::Mat valid;
  // K robust differences T − S at the vertices (e.g. patch medians, colour
  // module); when given they are d_k at the seam vertices instead of the 3×3
  // bilinear means. Vertices on the seam must have one.
  std::vector<cv::Vec3f> seam_difference;
  // K flags: the seam difference at this vertex can be trusted (both images
  // show the face's skin there, colour.h skin_like()); empty = all. Along
  // each seam loop an untrusted d_k is replaced by the linear interpolation
  // of the nearest trusted ones on either side — the source's hair across a
  // forehead corner or the target's shadowed jaw line then cannot lift the
  // brows or darken a cheek. A loop with no trusted vertex keeps its own.
  std::vector<uint8_t> seam_trusted;
  // K membrane values r(v) to use as they are (e.g. vertex_membrane() smoothed
  // in time); empty = computed here from the seam.
  std::vector<cv::Vec3f> vertex_membrane;
};

// The membrane at the vertices, before rasterising: r(v) (0 outside the region).
struct VertexMembrane {
  std::vector<cv::Vec3f> r;        // K
  std::vector<uint8_t> in_region;  // K: vertex of a region triangle, r defined
  int seam_vertices = 0, region_vertices = 0;
};
// What blend_frame computes from the seam (see the contract): MVC of the
// robust, bounded seam differences at the region's vertices. With
// seam_difference given, the images are not needed (may be empty).
VertexMembrane vertex_membrane(const BlendInput& in, const BlendOptions& options = {});
// Per vertex, a Gaussian (σ frames) over the frames where the vertex is in the
// region: the membrane follows the face on the mesh, so this takes out the
// frame-to-frame jitter of the seam colours without smearing motion. Frames
// where a vertex is outside the region keep 0 there.
void smooth_membrane_in_time(std::vector<VertexMembrane>& frames, double sigma_frames);
// smooth_membrane_in_time()'s r for one frame, from the frames around it as
// far as they are known: window[i] is frame centre − c + i (c = `centre`),
// null where there is none. With every frame in reach given, the same values.
std::vector<cv::Vec3f> smoothed_membrane_at(const std::vector<const VertexMembrane*>& window, size_t centre,
                                            double sigma_frames);

struct BlendOutput {
  cv::Mat image;     // CV_8UC3 composite
  cv::Mat membrane;  // CV_32FC3 r(x) inside the region, 0 outside (debug, metrics); covers only `box`
  cv::Rect box;      // membrane's pixels: row y, column x of it is image pixel (box.x + x, box.y + y); region is 0 outside
  cv::Mat region;    // CV_8U 255 where the composite may differ from the target (frame-sized)
  // r at image pixel (x, y): 0 outside box.
  cv::Vec3f membrane_at(int x, int y) const {
    return box.contains({x, y}) ? membrane.at<cv::Vec3f>(y - box.y, x - box.x) : cv::Vec3f(0, 0, 0);
  }
  int seam_vertices = 0;    // vertices of the polygon the membrane was built on
  int region_vertices = 0;  // vertices r was computed at
};

BlendOutput blend_frame(const BlendInput& in, const BlendOptions& options = {});

// The composite's inward feather, over `roi` (inside the frame) of a
// frame-sized CV_8U `region` (0 / 255): CV_8U, 1 + the number of 3 × 3
// erosions of the region a pixel survives, up to ⌈feather_px⌉ + 1, and 0
// outside the region. The frame's edge counts as inside (it is no seam).
// Pixels past `roi` are read from `region`, so a sub-rectangle gets the
// values of the whole frame. blend_frame() composites with α =
// feather_alpha(steps, feather_px); what paints over its result under the
// ramp (parse.h's erasers) takes the same α from here.
cv::Mat feather_steps(const cv::Mat& region, const cv::Rect& roi, float feather_px);
inline float feather_alpha(int steps, float feather_px) {
  return std::min(1.0f, static_cast<float>(steps) / (feather_px + 1));
}

// The boundary of the union of the triangles whose three vertices are
// source-labelled, as closed vertex loops (each boundary edge used once,
// oriented as the triangles), the loop with the most vertices first.
// A vertex where the region pinches may appear twice in one loop.
std::vector<std::vector<int32_t>> source_region_loops(const Topology& topology,
                                                      const std::vector<uint8_t>& source_label);

// A picture for --debug: the composite dimmed to 40 % outside the region,
// inside it ‖r(x)‖ (L2 over B, G, R) on the turbo colour map from 0 (dark blue)
// to the frame's maximum (dark red), the region outline in white, and the
// maximum in grey levels written in the top-left corner.
cv::Mat draw_membrane(const BlendOutput& out);

// --- comparator (c): the classic face swap -----------------------------------

cv::Mat classic_swap(const cv::Mat& source, const std::array<cv::Point2f, 68>& source_landmarks,
                     const cv::Mat& target, const std::array<cv::Point2f, 68>& target_landmarks);

// CV_8U mask (255) of the convex hull of 68 points, as classic_swap composites it.
cv::Mat landmark_hull_mask(cv::Size size, const std::array<cv::Point2f, 68>& landmarks);

// --- metrics -----------------------------------------------------------------

// Whether `frame` repeats `previous` inside `box` (clipped to the frame): the
// mean absolute difference of their grey levels there is at most `level`
// (8-bit levels). A clip converted up to a higher rate by repeating frames (a
// 24 or 25 fps film padded to 30) has such repeats, re-encoded: on the shared
// talking clips a repeat differs by 0.00–0.17 levels over the face, a real
// step by 0.5–5; a still face speaking, by 0.07 and up. Both 8-bit BGR or
// grey, one size; false for an empty box. O(box pixels).
bool repeats_frame(const cv::Mat& frame, const cv::Mat& previous, cv::Rect box, double level = 0.1);

// PSNR in dB of a against b (same size and type, 8-bit, any channels) over
// the pixels where mask ≠ 0, all channels pooled: 10 log10(255² / MSE);
// +infinity when they are equal there. Error if the mask is empty.
double psnr_inside(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask);

// Temporal flicker of `output` relative to `target` (n ≥ 2 frames each, 8-bit
// BGR, one size): for t = 0 … n−2, the flow F from target(t+1) to target(t)
// (DIS, grey) warps a frame at t onto t+1: W_t(X)(p) = X(t)(p + F(p)),
// bilinear. E(X) = Σ_t Σ_{p ∈ mask(t+1)} |X(t+1)(p) − W_t(X)(p)| (channels
// pooled) / count; the result is E(output) / E(target) — 1 = as steady as the
// target, larger = flickers more. masks: n CV_8U masks (≠ 0 = inside), or
// empty = the whole frame. Border pixels whose flow leaves the frame are
// skipped. Error if E(target) = 0 (a perfectly still target).
double temporal_flicker(const std::vector<cv::Mat>& output, const std::vector<cv::Mat>& target,
                        const std::vector<cv::Mat>& masks);

// The same measure streamed frame by frame for several outputs at once (the
// methods of one eval run), so no video is held in memory and the target's
// flow is computed once per frame pair for all of them. add() frame t: the
// target, one frame per output (always `outputs` of them), the mask of frame t
// (empty = whole frame). flicker(i) = E(output i) / E(target) over the frames
// so far; it equals temporal_flicker() on the same frames. Errors as there.
// worst_frame(i): the frame t (≥ 1) whose step from t−1 adds the most to
// output i's flicker — the largest per-pixel residual above the target's own
// at that step (−1 before two frames).
// What a flicker meter has pooled (FlickerMeter, FaceFlickerMeter): the
// target's and each output's residual sums over the steps so far, and each
// output's worst step. flicker() and worst_frame() as the meters' own.
struct FlickerPool {
  explicit FlickerPool(int outputs);  // Error for fewer than one output
  int frames = 0;                     // frames added (steps = frames − 1)
  double target_sum = 0, target_count = 0;
  std::vector<double> sum, count;
  std::vector<double> worst_excess;
  std::vector<int> worst_frame;
  double flicker(int output) const;
  int worst(int output) const;
};

class FlickerMeter {
 public:
  explicit FlickerMeter(int outputs = 1);
  void add(const cv::Mat& target, const std::vector<cv::Mat>& outputs, const cv::Mat& mask = cv::Mat());
  int frames() const { return pool_.frames; }
  double flicker(int output = 0) const;
  int worst_frame(int output = 0) const;

 private:
  FlickerPool pool_;
  cv::Mat prev_target_, prev_grey_;
  std::vector<cv::Mat> prev_outputs_;
};

}  // namespace facebooth
