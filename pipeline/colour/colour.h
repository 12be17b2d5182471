// facebooth colour: robust colour samples on the mesh and the colour and
// lighting transfer that matches the aligned source to the target before the
// seam (the paper has none and names this as its limitation).
//
// Takes (per frame): the aligned source (align_frame's image and coverage),
//   the target frame, the projected mesh (xy, 2 × K pixels) and which
//   vertices take part; the model (for the skin vertices).
// Guarantees:
//   - robust_vertex_colours(): per vertex, the per-channel MEDIAN of the
//     covered pixels of a (2r+1)² patch around its projected position, so a
//     specular spot, a hair strand or an edge pixel cannot move it; valid only
//     where at least half the patch is covered (and the vertex asked for). The
//     seam (Eq. 7–8), the membrane and the gain field all use these samples.
//   - skin_vertices(): the vertices of the model's skin — the face minus the
//     eyes, brows, lips and mouth interior, nostrils and the fan centres of the
//     eye and mouth holes (decided on the mean face's (x, y) from the 68
//     landmark vertices, like default_core).
//   - gain_field(): the transfer in two parts, both fitted on the valid skin
//     vertices, so that transfer(S) ≈ T in the low frequencies of the skin:
//     1. BRIGHTNESS, one gain g_v for all three channels: the log-ratio of
//        luma log((Y_T+4)/(Y_S+4)) is fitted by
//        l = argmin Σ_skin w_v (l_v − ρ_v)² + μ Σ_edges (l_u − l_v)² + ε Σ_v l_v²
//        (one sparse K × K solve) with Huber weights from two reweighting
//        passes (outliers: hair, occluders, specular spots, beard or make-up
//        that is identity, not light), then split into a TONE exp(l0), l0 the
//        median log-ratio (clamped to [1/4, 4]), and a SHADING exp(l_v − l0)
//        bounded to ×/÷1.6: g_v = exp(l0 + s_v). Highlights roll off into 255
//        (a soft knee at 224) instead of clipping.
//     2. COLOUR, one similarity of the CIE Lab chroma plane about grey per
//        frame, z ∈ ℂ with (a + ib) ↦ z (a + ib): it takes the brightened
//        source skin's median chroma onto the target's (|z| within ×/÷1.5,
//        the turn within ±20°: at ×2 and 34° a light face put on a dark one
//        under a teal light came out yellow-green with orange lips, d10 →
//        grid). Grey stays grey — eye whites and teeth do not take
//        the skin's tint, which a per-channel gain would give them (a dark
//        skin brightened into a light one turned the eye whites lilac) — and
//        no vertex gets a hue of its own (a tinted eye socket, a beard lit pink).
//     μ sets the cut-off: with the default 2 the field varies over about a
//     fifth of the face (shading, skin tone), not over features — those are
//     not skin, so the target's eyes, brows or mouth never show through; a
//     coloured light across the face is left to the seam's membrane. Frames
//     with fewer than 12 valid skin vertices get the identity (valid = false).
//   - smooth_gains_in_time(): a Gaussian (σ frames) over each vertex's log
//     gain and over z across the valid frames — the field follows the face
//     (it lives on the mesh), so this removes per-frame flicker, not motion.
//   - apply_gain_in_place(): the brightness gain interpolated barycentrically across
//     the triangles of the projected mesh, on covered pixels only, then the
//     chroma turn; the result stays in range (a pixel that would pass 255
//     gets a smaller gain in all three channels, not a clipped channel).
//   - ColourMode::Off: the caller skips all of this (gains of 1); `--colour
//     auto|off` and the config key `replay.colour` choose.
// Why a gain field on the mesh rather than a global statistics transfer or
//   spherical-harmonic shading: a global mean/σ transfer in Lab fixes skin tone
//   but not a light from one side; SH shading needs albedo and normals the
//   coarse 469-vertex mesh only roughly has, and fails on hard shadows. The
//   smooth ratio field does both tone and low-frequency shading, follows the
//   face through pose changes, costs K samples a frame, and can be smoothed in
//   time per vertex.
// Cost: robust_vertex_colours ≈ K × (2r+1)² median samples (≈ 0.3 ms for 469
//   vertices, r = 3); gain_field one sparse LDLT of K × K (≈ 0.3 ms; a
//   GainSolver orders and analyses it once, then factorises per frame);
//   apply_gain_in_place O(face pixels) (≈ 1 ms at 640×480).
// Errors: facebooth::Error "colour: <problem>" for inconsistent sizes.
// Thread-safety: pure functions, except a GainSolver (one a thread).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/model/model.h"

namespace facebooth {

enum class ColourMode { Auto, Off };
ColourMode parse_colour_mode(const std::string& s);  // "auto" | "off"
const char* to_string(ColourMode m);

struct VertexColours {
  std::vector<cv::Vec3f> colour;  // K, BGR 0..255 (0 where not valid)
  std::vector<uint8_t> valid;     // K
};

// Median of the covered pixels of the (2·radius+1)² patch at each wanted
// vertex (want empty = every vertex). coverage: CV_8U (≠ 0 = valid pixel) or
// empty (all pixels valid). Pixels outside the frame do not count.
VertexColours robust_vertex_colours(const cv::Mat& bgr, const cv::Mat& coverage, const Eigen::Matrix2Xf& xy,
                                    const std::vector<uint8_t>& want, int radius);

// The patch radius for a face of this inter-ocular distance (pixels): 2.5 %
// of it, 1 … 6 px.
int sample_radius(double iod_px);

std::vector<uint8_t> skin_vertices(const FaceModel& model);

// Which sampled vertices look like this face's skin in this frame: valid, a
// luma at least `min_luma_ratio` of the median luma of the valid `skin`
// vertices, and a CIE Lab chroma within max(min_chroma, 3 robust σ) of their
// median chroma. Hair across the forehead, a shadowed jaw line, the
// background past the cheek fail; the skin under a light from one side
// passes. All zeros when fewer than 12 skin vertices are valid. The membrane
// trusts seam differences only where both images pass (blend.h).
std::vector<uint8_t> skin_like(const VertexColours& colours, const std::vector<uint8_t>& skin,
                               double min_luma_ratio = 0.6, double min_chroma = 8);

struct ColourOptions {
  double smoothness = 2;     // μ: larger = smoother field
  double time_sigma = 15;    // frames, smooth_gains_in_time
  int min_skin_vertices = 12;
};

struct GainField {
  std::vector<cv::Vec3f> gain;        // K, the brightness gain (the three channels equal)
  cv::Vec2f chroma = cv::Vec2f(1, 0);  // z = re + i·im, the Lab chroma similarity
  bool valid = false;
};

// source: robust colours of the aligned (uncorrected) source, target: of the target.
GainField gain_field(const Topology& topology, const VertexColours& source, const VertexColours& target,
                     const std::vector<uint8_t>& skin, const ColourOptions& options = {});

// gain_field() for frame after frame of one topology: the mesh's edges, the
// sparse system's pattern and its fill-reducing (AMD) ordering are built once
// here, so a fit only factorises (three times). The same field, bit for bit,
// as gain_field(). Not thread-safe: one a thread (replay keeps one per worker).
class GainSolver {
 public:
  GainSolver(const Topology& topology, size_t vertex_count, const ColourOptions& options = {});
  ~GainSolver();
  GainSolver(GainSolver&&) noexcept;
  GainSolver& operator=(GainSolver&&) noexcept;
  GainField operator()(const VertexColours& source, const VertexColours& target, const std::vector<uint8_t>& skin);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

void smooth_gains_in_time(std::vector<GainField>& fields, double sigma_frames);
// smooth_gains_in_time()'s value for one frame, from the frames around it
// as far as they are known (a clip being recorded): window[i] is frame
// centre − c + i's field (c = `centre`), null where there is none (before the
// clip's start, past the newest frame). With every frame of the clip in
// reach given, the same gains as smooth_gains_in_time().
GainField smoothed_gain_at(const std::vector<const GainField*>& window, size_t centre, double sigma_frames);
// A field's log-gains taken once (3 a vertex), for smoothed_gain_at() frame after frame.
struct LogGainField {
  std::vector<double> log_gain;  // 3K
  cv::Vec2f chroma = cv::Vec2f(1, 0);
  bool valid = false;
};
LogGainField log_gains(const GainField& field);
// The same from log-gains; no gains at all (empty) where there is nothing to
// smooth (σ ≤ 0, or no valid field in the window): the frame keeps its own.
GainField smoothed_gain_at(const std::vector<const LogGainField*>& window, size_t centre, double sigma_frames);

// The aligned source (CV_8UC3) colour-matched in place: its covered pixels
// inside the mesh take the gain, the rest stay as they are (black where
// align_frame drew nothing). No frame-sized copy: the caller's frame must be
// its own (clone first to keep the original).
void apply_gain_in_place(cv::Mat& aligned, const cv::Mat& coverage, const Topology& topology,
                         const Eigen::Matrix2Xf& xy, const GainField& gain);

// For --debug: the target dimmed to 40 %, and over the mesh the gain field as
// grey level, 128 + 128 log2 g (mid grey = no change, white = the source is
// doubled there), skin vertices as orange dots, and the chroma turn |z|, arg z
// as text.
cv::Mat draw_gain(const cv::Mat& target, const Topology& topology, const Eigen::Matrix2Xf& xy,
                  const GainField& gain, const std::vector<uint8_t>& skin);

// The transfer per vertex (the seam's source samples after the transfer).
std::vector<cv::Vec3f> apply_gain(const std::vector<cv::Vec3f>& colours, const GainField& gain);

}  // namespace facebooth
