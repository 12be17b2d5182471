// facebooth capture: a libcamera camera (Raspberry Pi camera modules; UVC too).
//
// Contract: LibcameraCamera is a Camera (camera.h) over libcamera 0.0.3
// (Debian 12). Every libcamera call lives in libcamera_camera.cpp, behind a
// pimpl, so nothing else in facebooth sees libcamera headers.
// - start(): a CameraManager is started (libcamera allows one per process:
//   the camera owns it from start() to stop()), the camera with `id` (empty:
//   the first one listed) is acquired, a VideoRecording (else Viewfinder)
//   configuration is asked for width x height in the first pixel format the
//   stream offers of RGB888 (BGR in memory: no conversion), BGR888, YUYV,
//   MJPEG, and validated — format() is what validate() left (sizes get
//   adjusted), fps the asked rate clamped to the camera's FrameDurationLimits
//   (set at start when the camera has that control; a camera without it —
//   UVC in 0.0.3 — runs at its own rate, and format().fps is then only the
//   asked one: the rate is not read back). A
//   FrameBufferAllocator gives the buffers, each plane is mmapped through its
//   dmabuf fd, one Request per buffer is queued.
//   Errors: "libcamera:<id>: no such camera (cameras found: none)" (or the
//   list of ids), "...: camera busy (acquired by another program?)",
//   "...: offers none of RGB888, BGR888, YUYV, MJPEG", "...: <call> failed: <errno name>".
// - next(): waits for a completed Request (libcamera's thread hands it over
//   through a mutex and condition variable), converts its buffer to BGR,
//   re-queues it. pts_us from the SensorTimestamp metadata (ns, documented as
//   CLOCK_BOOTTIME = CLOCK_MONOTONIC without suspend; the buffer timestamp if
//   absent; the dequeue time if 10 s off) - clock_origin_us(), forced strictly
//   increasing; index = sequence - the stream's first. A buffer with
//   FrameError or a corrupt JPEG is skipped (skipped_frames()). The camera's
//   `disconnected` signal makes next() return Error "libcamera:<id>: camera
//   disconnected after N frames".
// - stop(): camera stop (cancelling requests), free buffers, release, manager
//   stopped. Never throws.
// Spec: libcamera:[<id>][?width=W&height=H&fps=F] defaults 640x480 at 30.
// Untested here without a camera: everything after "camera found".
#pragma once

#include <memory>
#include <string>

#include "capture/camera.h"

namespace facebooth {

struct LibcameraCameraOptions {
  std::string id;  // empty: the first camera
  int width = 640;
  int height = 480;
  double fps = 30;
  int buffers = 4;
};

LibcameraCameraOptions parse_libcamera_camera_spec(const std::string& spec);

class LibcameraCamera final : public Camera {
 public:
  explicit LibcameraCamera(LibcameraCameraOptions options);
  ~LibcameraCamera() override;

  void start() override;
  CameraResult next(std::chrono::microseconds timeout) override;
  void stop() override;

  std::string description() const override;
  CameraFormat format() const override { return format_; }
  int64_t clock_origin_us() const override { return origin_us_; }

  int64_t skipped_frames() const { return skipped_; }

  struct Impl;  // libcamera state (libcamera_camera.cpp)

 private:
  CameraResult fail(const std::string& problem);

  LibcameraCameraOptions options_;
  std::unique_ptr<Impl> impl_;
  CameraFormat format_;
  int64_t origin_us_ = 0;
  std::string error_;
  int64_t delivered_ = 0;
  int64_t skipped_ = 0;
  bool have_first_ = false;
  uint32_t first_sequence_ = 0;
  int64_t last_pts_ = -1;
};

}  // namespace facebooth
