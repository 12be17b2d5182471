// facebooth track: the face in every frame of a take (paper §4, "Tracking").
//
// Takes: frames (BGR), a FaceModel and a LandmarkDetector (dlib HOG + 68
//   points, pipeline/landmarks).
// Produces: a Track — one FaceState per frame: pose (s, R, t, scaled
//   orthographic), expression and viseme weights, the detected landmarks and
//   a confidence, or tracked = false where there is no face ("no face" before
//   the first detection, "lost" after one) — plus ONE identity for the whole
//   sequence and the model's content hash.
// Guarantees:
//   - Detection (HOG) runs on the first frame and whenever the track is lost;
//     otherwise the 68-point fit is seeded from the previous face, predicted
//     by pyramidal Lucas–Kanade flow. With several faces the largest is taken
//     at start; on re-detection the one nearest the last known face.
//   - Per frame: markers = the 68 landmarks (the jaw-line ones slide along the
//     mesh contour of a turned head: each jaw landmark takes the outermost
//     vertex of a horizontal strip of the mesh in the current pose) plus LK
//     flow of ~80 projected mesh vertices from the previous frame (the paper's
//     optical-flow tracking, as soft markers). Pose by Gauss–Newton warm
//     started from the previous frame, then expression and viseme (Eq. 3–4 on
//     2D markers) with a temporal prior toward the previous frame's weights,
//     then a One-Euro filter on pose and weights (reset when the face is lost).
//   - Identity: fitted jointly over many frames (one summed normal system of
//     Eq. 4 across frames) and then held constant. The model's 16-scan
//     identity space cannot follow every face (the paper says as much and
//     used FaceGen), so the identity also carries a smooth corrective offset
//     field on the mesh, fitted over the same frames (track_internal.h). OnlineTracker uses the first
//     `identity_frames` confident frames, spread at least `identity_spacing`
//     apart, then freezes it (bounded memory: one r_id × r_id system).
//     track_frames() (offline) re-estimates it from frames spread over the
//     whole sequence, refits every frame with it, and smooths forward and
//     backward (zero lag).
//   - Key frames (paper, "Key framing"): user-corrected markers for some frames
//     pin those frames; between two key frames the sequence is fitted forward
//     from the earlier and backward from the later, blended linearly by
//     position, then refined (smoothed) over the whole sequence.
//   - confidence in [0, 1] from the landmark residual over the inter-ocular
//     distance (1 at ≤ 1.5 %, 0 at ≥ 8 %); a residual above `lost_iod` or a
//     face leaving the frame marks the frame lost and re-detects on the next.
//   - Track files (save/load) are versioned JSON carrying the model hash:
//     loading with another model is an Error naming the file and both hashes.
// Cost (one core, 640×480, default model): ~8–12 ms a frame on the fly
//   (landmark fit ~1.5 ms with SubPixel::kUpscale2 (was ~6 ms + a 7 ms crop before
//   landmarks.cpp evaluated the cascade itself), LK ~1 ms, model fits ~1 ms);
//   detection ~40–160 ms when lost. Offline adds ~1 ms a frame.
// Errors: facebooth::Error, one line naming the input.
// Threads: an OnlineTracker is single-threaded; the model is shared read-only.
//   track_video() uses two threads (TrackOptions::parallel, halves of ≥ 30
//   frames): ~0.55× the one-thread wall time on two cores; the joined
//   sequence is refitted and smoothed as one, so the only difference from one
//   pass is a fresh detection at the middle frame.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/common/frame.h"
#include "pipeline/landmarks/landmarks.h"
#include "pipeline/model/model.h"

namespace facebooth {

class Progress;

struct TrackOptions {
  SubPixel subpixel = SubPixel::kUpscale2;
  int detect_upsample = -1;       // -1: 1 when the frame's short side < 400 px, else 0
  int identity_frames = 15;       // frames whose markers fit the shared identity
  int identity_spacing = 2;       // at least this many frames apart (on the fly)
  bool use_flow = true;           // LK flow of mesh vertices as soft markers
  float flow_weight = 0.1f;       // per flow marker, relative to a landmark's 1
  float jaw_weight = 0.5f;        // jaw-line landmarks are the least reliable
  float expression_prior = 0.002f; // temporal prior toward the previous weights (solve_attribute)
  float ridge = 1e-4f;             // expression and viseme (Eq. 4's ridge toward the mean)
  float identity_ridge = 1e-3f;
  // Ridge of the identity's corrective offsets (relative to the data): 0 = none,
  // only the model's identity space; larger = offsets held closer to zero.
  double identity_offsets = 0.05;
  double identity_offset_radius = 0.1;  // RBF width that spreads them, × face height (brow–chin)
  double lost_iod = 0.12;         // landmark RMS residual / inter-ocular distance that means lost
  // One-Euro filter (Casiez et al. 2012) on pose and weights, cut-offs in Hz.
  double filter_min_cutoff = 8.0;
  double filter_beta = 0.02;      // per unit of the signal's speed (pixels/s for translation)
  bool filter = true;
  // track_video(): the video's two halves tracked at the same time on two
  // threads (two on-the-fly trackers; the second starts by detecting the
  // face), then the offline steps over the joined sequence. false: one pass.
  bool parallel = true;
};

struct FaceState {
  bool tracked = false;
  bool detected = false;   // HOG detection ran on this frame
  bool keyframe = false;   // pinned by user markers
  float confidence = 0;
  Pose pose;
  Eigen::VectorXf expr, vis;
  Landmarks68 landmarks;   // as detected (sub-pixel); user markers on key frames
  double landmark_error_iod = 0;  // RMS fitted-model vs detected landmark distance / IOD
};

struct Track {
  static constexpr int kFileVersion = 1;
  std::string model_hash;
  std::string video;       // where it came from (for people)
  int width = 0, height = 0;
  double fps = 0;
  Eigen::VectorXf identity;
  Eigen::Matrix3Xf identity_offsets;  // 3 × K model-space corrective offsets (or empty)
  std::vector<FaceState> frames;
  std::vector<int64_t> pts_us;

  Weights weights(size_t t) const;  // {identity, expr, vis} of frame t (mean weights if untracked)
  // Model-space vertices f(t) (3K, identity offsets included) and their image
  // positions (2 × K) in frame t. Also the neutral face of the identity.
  Eigen::VectorXf face(const FaceModel& model, size_t t) const;
  Eigen::Matrix2Xf vertices_2d(const FaceModel& model, size_t t) const;
  Eigen::VectorXf neutral_face(const FaceModel& model) const;
  size_t tracked_count() const;
  double mean_confidence() const;          // over tracked frames
  double mean_landmark_error_iod() const;  // over tracked frames

  void save(const std::string& path) const;  // atomic
  // Throws Error("<path>: …") on a bad file, or when `model` is given and its
  // hash differs from the track's.
  static Track load(const std::string& path, const FaceModel* model = nullptr);
};

// Markers a user corrected (Fig. 3): JSON {"keyframes":[{"frame":N,"landmarks":[[x,y]×68]}]}.
struct Keyframe {
  int frame = 0;
  std::array<cv::Point2f, kNumLandmarks> landmarks{};
};
std::vector<Keyframe> load_keyframes(const std::string& path);

// One frame's markers as the tracker measured them (kept by the offline pass).
struct FrameMarkers {
  std::vector<int32_t> vertices;   // model vertices
  Eigen::Matrix2Xd points;         // their image positions
  Eigen::VectorXd weights;         // per marker
};

class OnlineTracker {
 public:
  OnlineTracker(const FaceModel& model, LandmarkDetector detector, TrackOptions options = {});
  ~OnlineTracker();
  OnlineTracker(OnlineTracker&&) noexcept;
  OnlineTracker& operator=(OnlineTracker&&) noexcept;

  // Tracks one frame; frames must come in order. Returns that frame's state.
  // `corrected`: user markers for this frame (a key frame) instead of dlib's.
  const FaceState& push(const Frame& frame, const std::array<cv::Point2f, kNumLandmarks>* corrected = nullptr);
  // The identity weights in use (mean until enough confident frames were seen).
  const Eigen::VectorXf& identity() const;
  // The identity's corrective offsets in use (3 × K; empty until estimated).
  const Eigen::Matrix3Xf& identity_offsets() const;
  bool identity_frozen() const;
  // Everything pushed so far; identity = the current one. Leaves the tracker usable.
  Track track() const;
  // The markers of every frame pushed so far (only with keep_markers).
  const std::vector<FrameMarkers>& markers() const;
  void keep_markers(bool on);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Offline: the whole sequence (already decoded) tracked on the fly, then the
// identity re-estimated over the sequence, every frame refitted with it,
// key frames pinned and blended, and a forward–backward smoothing.
Track track_frames(const std::vector<Frame>& frames, double fps, const FaceModel& model,
                   const LandmarkDetector& detector, const TrackOptions& options = {},
                   const std::vector<Keyframe>& keyframes = {}, Progress* progress = nullptr);

// Decodes `video` one frame at a time and tracks it as track_frames() does (no
// frame is held once the on-the-fly pass has seen it), the two halves at once
// (TrackOptions::parallel; not when frames_out is given). frames_out (if
// given) receives the decoded frames.
Track track_video(const std::string& video, const FaceModel& model, const LandmarkDetector& detector,
                  const TrackOptions& options = {}, const std::vector<Keyframe>& keyframes = {},
                  Progress* progress = nullptr, std::vector<Frame>* frames_out = nullptr);

// For people: mesh wireframe (green), fitted landmarks (red), detected
// landmarks (yellow), confidence and pose text drawn over the frame.
cv::Mat draw_track_overlay(const cv::Mat& frame, const FaceModel& model, const Track& track, size_t t);

}  // namespace facebooth
