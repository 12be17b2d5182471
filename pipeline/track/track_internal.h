// Internals shared by the on-the-fly and offline trackers (not a public header).
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>

#include "pipeline/track/one_euro.h"
#include "pipeline/track/track.h"

namespace facebooth::track_detail {

// Jaw-line landmarks of a turned head: dlib puts them on the visible outline,
// which on the far side is the silhouette of the cheek, not a fixed vertex.
// For each side jaw landmark (0–5, 11–16) a horizontal strip of the mesh at
// its height, between the face's mid-line and the landmark's own vertex, holds
// the candidates; in a given pose the one furthest out along the face's
// rotated x-axis is the contour point. Chin landmarks (6–10) stay fixed.
class JawContour {
 public:
  JawContour() = default;
  JawContour(const FaceModel& model);
  // The 68 marker vertices for this pose and face (3K model-space vector).
  std::array<int32_t, kNumLandmarks> vertices(const Pose& pose, const Eigen::VectorXf& face) const;

 private:
  std::array<int32_t, kNumLandmarks> fixed_{};
  std::array<std::vector<int32_t>, kNumLandmarks> candidates_;
  std::array<int, kNumLandmarks> side_{};  // -1 subject's right (x < 0), +1 left, 0 fixed
};

// ~n mesh vertices spread over the face (farthest-point sampling on the mean
// face, boundary loop and hole centres excluded), with their mean-face normals.
struct FlowVertices {
  std::vector<int32_t> vertices;
  Eigen::Matrix3Xd normals;
};
FlowVertices choose_flow_vertices(const FaceModel& model, int n);

// The sequence's identity: model weights plus a smooth corrective displacement
// of the mesh (3 × K, model space; empty = none) for what the model's
// identity space cannot express (see refine_identity).
struct Identity {
  Eigen::VectorXf w;
  Eigen::Matrix3Xf offsets;
};
Eigen::Matrix3Xd face_points(const FaceModel& model, const Identity& id, const Eigen::VectorXf& expr,
                             const Eigen::VectorXf& vis, const std::vector<int32_t>& vertices);

struct FitResult {
  Pose pose;
  Eigen::VectorXf expr, vis;
  double rms_px = 0;        // over the landmark markers
  double error_iod = 0;     // rms_px / inter-ocular distance
};

// The per-frame fit: pose (warm-started from prev), then expression and
// viseme with the temporal prior toward prev (when given), `rounds` times.
// The first `landmark_count` markers are the landmarks (residual, contour).
// With a contour, the jaw landmarks' vertices in `markers` are re-chosen for
// the pose (so the caller's markers carry the contour vertices afterwards).
FitResult fit_frame(const FaceModel& model, const Identity& identity, FrameMarkers& markers,
                    int landmark_count, const FitResult* prev, const JawContour* contour,
                    const TrackOptions& options, double iod, int rounds);

// One frame that informs the identity.
struct IdentitySample {
  FrameMarkers markers;
  FitResult fit;
  double iod = 1;
};
// Identity over many frames, the paper's "computed over the full sequence and
// held constant": alternately (1) the identity weights from one normal system
// summed over all samples (Eq. 4), (2) each sample's pose/expression/viseme
// refitted, (3) the corrective offsets: per landmark vertex a 3-vector shared
// by all samples (a 3×3 ridge solve each, its depth seen through the samples'
// different rotations), spread over the mesh by Gaussian RBF interpolation.
// Updates identity and the samples' fits.
void refine_identity(const FaceModel& model, std::vector<IdentitySample>& samples, Identity& identity,
                     const TrackOptions& options, const JawContour* contour, int rounds = 2);

// Frames whose landmark residual is below this (× IOD) may inform the identity:
// the model's own identity space leaves ~0.05 on real faces before the offsets.
inline constexpr double kIdentitySampleIod = 0.08;

double inter_ocular(const Landmarks68& lm);
// Mean image distance of the fitted landmark vertices (the first 68 markers'
// vertices, contour-adjusted) to the detected landmarks, over the IOD.
double landmark_error_iod(const FaceModel& model, const Identity& identity, const FitResult& fit,
                          const FrameMarkers& markers, double iod);
float confidence_from_error(double error_iod);

// Smooths pose + weights with One-Euro filters (translation in face sizes).
class StateFilter {
 public:
  explicit StateFilter(const TrackOptions& o);
  void reset();
  void apply(FitResult& r, double dt, double face_px);

 private:
  OneEuro translation_, scale_, rotation_, expr_, vis_;
};

// Linear blend of two fits (rotation by quaternion slerp), alpha = weight of b.
FitResult blend(const FitResult& a, const FitResult& b, double alpha);

}  // namespace facebooth::track_detail
