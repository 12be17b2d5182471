// facebooth align: spatial alignment and partial-replacement masks (paper §5, Eq. 5).
//
// Takes: the source geometry f_S(t) (3K floats in model space, from the
//   tracker), the source pose and frame, and the target pose of the same
//   (retimed) instant; the model's Topology.
// Guarantees:
//   - align_frame(): Eq. 5, f'_S = s_T R_T (c + k (f_S − c)) + t_T with c the
//     centroid of f_S and k = AlignOptions::cover_scale (the paper's single
//     global scale, Limitations). Texture coordinates are f_S in the SOURCE
//     pose projected into the source frame, sampled bilinearly.
//     A target pixel is drawn (coverage 255) only if its nearest triangle is
//     front-facing in the target pose (z-buffer) AND the same surface point is
//     front-facing and unoccluded in the source frame (a source z-buffer), so
//     parts the source camera never saw stay black instead of smearing the
//     occluder's pixels in (paper, Limitations: occluded source regions);
//     but cracks up to kCrackPx wide between drawn pixels (a crease of the
//     source's tracked mesh) are drawn from the pixels beside them (fill_cracks).
//     Pixel centres are at integer coordinates (OpenCV's convention).
//   - Masks are vertex masks (K bytes, 1 = replace), so they follow the face.
//     region_mask() and painted_mask() return closed regions: no isolated
//     vertices, every masked vertex on a triangle whose three vertices are
//     masked, tiny holes (≤ 3 vertices) filled, no pinch vertices, so the
//     boundary traces into simple closed loops.
//   - mask_boundary(): the outer boundary loop(s) of the masked triangles,
//     each in the triangles' winding order, concatenated longest first (one
//     loop for a connected mask: "face", "mouth"; two for "eyes").
//   - mask_core(): masked vertices at least `rings_inside` edges from the
//     boundary; if none is that deep, the deepest non-boundary vertices.
// Cost: align_frame is two z-buffer passes (source and target frame) over the
//   triangles' bounding boxes plus bilinear sampling of the covered pixels:
//   7.5 ms CPU at 640×480 for the 469-vertex default model, measured on a
//   busy shared 2-core machine (bench/bench_align); preview ≈ 1 ms. Masks
//   are O(K + triangles).
// Errors: facebooth::Error "align: …" / "mask …: …" for inputs that do not fit
//   the topology (wrong vertex count, empty or non-BGR frame, painted mask of
//   another size, unknown region name).
// Thread-safety: pure functions; no state.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/model/model.h"

namespace facebooth {

struct AlignOptions {
  double cover_scale = 1.0;  // the single global scale about the face's centroid (paper, Limitations)
};

struct AlignedFrame {
  cv::Mat image;                 // CV_8UC3, target size: the source face rendered in the target pose, black elsewhere
  cv::Mat coverage;              // CV_8U, 255 where a visible source triangle was drawn
  cv::Rect box;                  // image and coverage are 0 outside this rectangle (it may be larger than what was drawn)
  Eigen::Matrix2Xf target_xy;    // 2 × K: every vertex of f_S in the target pose (Eq. 5), pixels
  Eigen::Matrix2Xf source_xy;    // 2 × K: every vertex of f_S in the source pose (the texture coordinates), pixels
  std::vector<uint8_t> visible;  // K: 1 = inside the frame, on a target-front-facing triangle, passes the depth test
};

// Eq. 5 (see the contract). source_image: CV_8UC3.
AlignedFrame align_frame(const Topology& topology, const Eigen::VectorXf& source_face, const Pose& source_pose,
                         const cv::Mat& source_image, const Pose& target_pose, cv::Size target_size,
                         const AlignOptions& options = {});

// The global scale that makes the source face cover the target's: the ratio of
// the target's to the source's face extent, extent = RMS 3D distance of the
// boundary-loop vertices from their centroid in model space (pose-free, so it
// compares identities, not framing). 1 when the two faces are the same. It
// keeps features at their scale across lenses: a close-up wide-angle fit
// transferred onto a long-lens fit of the same face has eye spacing and
// nose-to-mouth within 3 % (tests/align/test_cover_scale.cpp).
double cover_scale(const Topology& topology, const Eigen::VectorXf& source_face, const Eigen::VectorXf& target_face);

// A named region of the model ("face", "eyes", "eyes-nose", "mouth"), closed;
// Error "mask \"name\": unknown region (…)" otherwise.
std::vector<uint8_t> region_mask(const Topology& topology, const std::string& name);

// A mask painted on the first target frame (any depth/channels, non-zero =
// replace; same size as the frame that gave `xy`) mapped onto the vertices
// visible there (nearest pixel of each visible vertex), then closed.
std::vector<uint8_t> painted_mask(const Topology& topology, const cv::Mat& painted, const Eigen::Matrix2Xf& xy,
                                  const std::vector<uint8_t>& visible);

// The mask's boundary loop(s): hard "target" labels for the seam.
std::vector<int32_t> mask_boundary(const Topology& topology, const std::vector<uint8_t>& mask);
// Vertices at least `rings_inside` edges inside the mask: hard "source" labels for the seam.
std::vector<int32_t> mask_core(const Topology& topology, const std::vector<uint8_t>& mask, int rings_inside = 3);

// The pixels of the target frame that the masked, covered part of the aligned
// face occupies (CV_8U 0/255): coverage ∧ (triangles with all three vertices masked).
cv::Mat mask_pixels(const AlignedFrame& aligned, const Topology& topology, const std::vector<uint8_t>& mask);

// The pixels the composite may use: coverage eroded by `margin_px` (so no
// pixel next to an uncovered one — a z-buffer hole, the source frame's edge,
// a rasteriser crack — is composited; CV_8U 0/255). The frame edge does not
// erode.
cv::Mat valid_source(const AlignedFrame& aligned, int margin_px = 2);

// The cracks in what align_frame() drew, up to `max_px` wide between
// drawn pixels on either side (a sliver of triangles folded in the source's
// tracked mesh — a crease beside the nose or the mouth — fails the source
// frame's facing test, and so would a hairline between two triangles), drawn
// from the drawn pixels within ⌈max_px/2⌉ of each: coverage 255 there, the
// image their mean. An undrawn area wider than that (what the source camera
// never saw) stays undrawn. Returns the pixels filled. O(the box).
int64_t fill_cracks(AlignedFrame& aligned, int max_px);
constexpr int kCrackPx = 4;  // align_frame() fills the cracks up to this wide

// For compositing: a small patch of vertices hidden only by a fold of the
// surface around it — connected hidden vertices, every vertex they share a
// triangle with visible, none on the mesh's edge, at most kMaxFoldVertices,
// each one's own pixel drawn (a tracked cheek creased by a wide-open mouth
// or a smile, the nose's tip dipping behind its wings) — is made visible:
// the face is seen there, through the fold's front, and the seam would
// otherwise cut a hole of their triangles into the new face for the
// target's own cheek, stubble or nose to show through. A hidden area that
// reaches the mesh's edge (the far side of a turned head) stays hidden.
// Returns how many vertices were shown. O(K + triangles).
constexpr size_t kMaxFoldVertices = 12;
int show_folded_vertices(const Topology& topology, AlignedFrame& aligned);

// A per-vertex field rasterised barycentrically across `triangles` at the
// projected positions xy (pixel centres at integer coordinates; shared edges
// are drawn by both triangles with the same values; where triangles overlap,
// those wound as most of the mesh's area is win over those turned the other
// way — a fold, a turned head's far side): `values` where `drawn`
// is 255, 0 elsewhere. Both cover only `box`, the bounding box of the drawn
// triangles clipped to the frame (row y, column x of them is image pixel
// (box.x + x, box.y + y)): nothing is allocated for the rest of the frame.
// O(box area + Σ triangle box area).
struct MeshField {
  cv::Mat values;  // CV_32FC3, box-sized
  cv::Mat drawn;   // CV_8U, box-sized
  cv::Rect box;
};
MeshField interpolate_on_mesh(const std::vector<std::array<int32_t, 3>>& triangles, const Eigen::Matrix2Xf& xy,
                              const std::vector<cv::Vec3f>& values, cv::Size size);

// For people: the target frame with the aligned source pasted where
// mask_pixels() is set (alpha 1, no blending); with `wireframe`, the visible
// masked triangles' edges (green) and the mask boundary (yellow) on top.
cv::Mat preview_frame(const cv::Mat& target, const AlignedFrame& aligned, const Topology& topology,
                      const std::vector<uint8_t>& mask, bool wireframe);

}  // namespace facebooth
