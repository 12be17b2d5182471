// faceboothd: one take — camera frames to a file on disk and to the tracker.
//
// Contract: record_take() starts the camera, then for every frame
//   1. writes it at once to the take (fb_media VideoWriter: a temporary name
//      beside `take_path`, renamed when the take ends — the take is on disk
//      before any processing starts);
//   2. offers it to the tracker thread (its own OnlineTracker with a cloned
//      LandmarkDetector) through a bounded queue of `queue_frames`. The
//      recording never waits for the tracker. If the queue is full, live
//      tracking stops feeding at that frame and, once the take file is
//      complete, the tracker catches up by decoding the take from that frame
//      on — so every frame is recorded AND tracked, exactly once, in order
//      (Track.frames.size() == frames); `tracked_live` says how many were
//      tracked while recording.
// Frames the camera lost (index gaps) are filled by repeating the last frame
// (`filled`), so the take runs at the camera's delivered fps in real time and
// its sound stays in sync. Odd sizes are cropped to even (H.264 4:2:0).
// The take ends after round(length_s × fps) frames, at a second press (a
// press ≥ 0.3 s after the one that started it and made after the first frame
// arrived — earlier presses, e.g. queued while the daemon started, are
// dropped), or when a finite (fake) camera ends.
// With audio_capture, sound is recorded from the first frame to the end
// (AudioRecorder) and muxed into the take; the take then has an AAC track.
// Failure (camera error, no frame for camera_timeout_s, no frames, audio
// failure): result.error is one line naming the camera; whatever was recorded
// is still finished to `take_path` (if ≥ 1 frame) so the failed take is kept.
// Cost: the caller's thread does capture + encode (~5–10 ms a 640×480 frame);
// the tracker ~10 ms a frame on another core.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "capture/camera.h"
#include "capture/trigger.h"
#include "pipeline/landmarks/landmarks.h"
#include "pipeline/model/model.h"
#include "pipeline/track/track.h"

namespace facebooth::daemon {

// A tracked frame of the take with the tracker's identity weights and offsets then.
using TrackedTakeFrame =
    std::function<void(const Frame& frame, const FaceState& state, const Eigen::VectorXf& identity,
                       const Eigen::Matrix3Xf& identity_offsets)>;

struct TakeRequest {
  std::string take_path;       // final .mp4 of the raw take
  double length_s = 10;
  int queue_frames = 90;
  double camera_timeout_s = 2;
  std::string audio_capture;   // "" or an AudioRecorder spec
  int64_t started_by_us = 0;   // steady time of the press that started it
  // Called after every frame (recorded, length) and once at the end of the take.
  std::function<void(int64_t recorded, int64_t length)> on_frame;
  std::function<void()> on_take_end;  // the take is over (before files are finished)
  // Once the camera runs (its delivered fps known), before the first frame
  // and the tracker start, on the recording thread (must be quick).
  std::function<void(double fps)> on_started;
  // Every recorded frame, on the recording thread (the kiosk preview; must be cheap).
  std::function<void(const cv::Mat& image)> on_image;
  // Every frame's tracked state, on the tracker's thread, in order.
  std::function<void(const FaceState& state)> on_tracked;
  // The same with the frame it was tracked on and the tracker's identity
  // weights then (the kiosk's composite preview; must be cheap: keep, don't work).
  std::function<void(const Frame& frame, const FaceState& state, const Eigen::VectorXf& identity)> on_tracked_frame;
  // The same with the identity's offsets, every frame (the streaming replay: keep, don't work).
  TrackedTakeFrame on_tracked_take;
};

struct TakeResult {
  std::string error;  // empty: a good take
  int64_t frames = 0, filled = 0, tracked_live = 0;
  double fps = 0;
  int width = 0, height = 0;
  Track track;        // one state per frame (when error is empty)
  std::string take;   // the take file, when ≥ 1 frame was recorded
  int64_t take_end_us = 0;  // steady time the last frame arrived / the take was stopped
};

TakeResult record_take(Camera& camera, Trigger& trigger, const FaceModel& model, const LandmarkDetector& detector,
                       const TakeRequest& request);

}  // namespace facebooth::daemon
