// facebooth capture: a camera that plays a file, with injectable faults.
//
// Contract: FakeCamera is a Camera (camera.h) whose sensor is a video file
// (anything facebooth::VideoReader reads) or a folder of *.png / *.jpg /
// *.jpeg images taken in file-name order (zero-pad the numbers). It exists so
// that the daemon and its tests can run without hardware, and so that every
// way a webcam misbehaves can be reproduced on demand.
// - Schedule: frame i has pts_us = round(i * 1e6 / fps) (+ any stall so far).
//   pace=Real delivers it at clock_origin_us() + pts_us (steady clock), like a
//   sensor; pace=Fast delivers as fast as decoding allows, pts unchanged.
//   fps: options.fps if > 0, else the video's own rate, else 25 (folders).
//   A late consumer gets the backlog immediately; nothing is lost for lateness.
// - index is the sequence number: it counts the sensor's frames, delivered or
//   not, and keeps counting across loops (loop=true rewinds the source, and pts
//   stay monotonic).
// - Faults, all keyed to sequence numbers i (not to positions in the file):
//   drop:       frames i in the list are never delivered (their content is
//               consumed: the scene moves on, as with a real lost frame);
//   drop_every: N > 0 drops every Nth frame, i.e. i = N-1, 2N-1, ...;
//               either way the next frame shows an index gap and a pts gap of
//               (dropped + 1) / fps.
//   stalls:     {at, seconds}: frame `at` and all later ones come `seconds`
//               later (the device went silent; next() returns Timeout
//               meanwhile). pts jump by `seconds`, index does not (no frame was
//               produced). In Fast mode the stall is still real wall time.
//   disconnect_after: N >= 0: after N frames delivered, next() returns Error
//               "fake:<source>: disconnected after N frames" until stop().
// - Errors, all "fake:<source>: <problem>": start() throws for "no such file
//   or folder", "no .png/.jpg/.jpeg images in folder", a first frame that
//   won't decode, or VideoReader's problem with a bad video. Mid-stream
//   failures (a truncated file, an image that won't decode or changes size)
//   become next()'s Error status.
// Thread safety and the rest: as Camera.
// Cost: one decode per frame, done before waiting so pacing is not delayed by
// it; loop reopens a video file (no seeking), images are read from disk anew.
//
// Spec string (make_camera / parse_fake_camera_spec):
//   file:<path>[?key=value[&key=value...]]      path: video or folder; it ends
//   keys: pace=real|fast (default real)         at the first '?', so it may
//         fps=<number>                          not contain one
//         loop=0|1
//         drop=<i>[,<i>...]
//         drop_every=<N>
//         stall=<at>:<seconds>[,<at>:<seconds>...]
//         disconnect=<N>
//   e.g. "file:clip.mp4?pace=real&loop=1&drop=5,9&stall=10:0.5&disconnect=30"
//   A repeated key: the last wins. Unknown keys and bad values throw Error
//   naming the spec and the key.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "capture/camera.h"

namespace facebooth {

struct FakeCameraOptions {
  enum class Pace { Real, Fast };
  struct Stall {
    int64_t at = 0;  // sequence number of the first late frame
    double seconds = 0;
  };

  std::string source;  // video file or image folder
  Pace pace = Pace::Real;
  double fps = 0;  // 0: the source's rate (video), 25 (folder)
  bool loop = false;
  std::vector<int64_t> drop;
  int64_t drop_every = 0;  // 0: off
  std::vector<Stall> stalls;
  int64_t disconnect_after = -1;  // < 0: never
};

FakeCameraOptions parse_fake_camera_spec(const std::string& spec);

class FakeCamera final : public Camera {
 public:
  explicit FakeCamera(FakeCameraOptions options);
  ~FakeCamera() override;

  void start() override;
  CameraResult next(std::chrono::microseconds timeout) override;
  void stop() override;

  std::string description() const override;
  CameraFormat format() const override { return format_; }
  int64_t clock_origin_us() const override { return origin_us_; }

  const FakeCameraOptions& options() const { return options_; }

  // What a sensor frame comes from; video and image-folder implementations
  // live in fake_camera.cpp.
  class Source;

 private:
  bool dropped(int64_t seq) const;
  // Reads the next source frame (rewinding when looping); false at the end.
  bool read_source(cv::Mat& out);
  // Decodes the next frame that isn't dropped into pending_; a status when
  // there is none (end of stream, sticky error).
  std::optional<CameraResult> fill_pending();
  std::string subject_message(const std::string& message) const;
  CameraResult fail(const std::string& problem);

  FakeCameraOptions options_;
  CameraFormat format_;
  std::unique_ptr<Source> source_;
  int64_t origin_us_ = 0;

  // Stream state, reset by start().
  bool started_ = false;
  bool ended_ = false;
  std::string error_;        // sticky Error status message, when non-empty
  int64_t seq_ = 0;          // sequence number of the next sensor frame
  int64_t delivered_ = 0;    // frames returned so far
  int64_t shift_us_ = 0;     // sum of stalls reached so far
  std::optional<cv::Mat> pending_;  // decoded frame `seq_`, waiting for its time
  std::chrono::steady_clock::time_point not_before_{};  // Fast mode stalls
};

}  // namespace facebooth
