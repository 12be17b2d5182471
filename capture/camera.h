// facebooth capture: the camera interface.
//
// Contract:
// - A Camera is created cheaply from its configuration (no device I/O), so a
//   daemon can hold one for a webcam that is not plugged in yet.
// - start() opens the device, negotiates a format and starts streaming; it
//   throws Error("<description>: <problem>") if it can't (missing device, busy,
//   no usable format, bad file for a fake). After start(), format() is what is
//   actually delivered, which may differ from what the config asked for
//   (drivers round sizes and rates). start() after stop() begins a new stream:
//   index and pts count from 0 again. start() on a started camera is a bug.
// - next(timeout) blocks at most `timeout` (plus one frame decode) and returns
//     Frame       — frame.image is owned BGR (CV_8UC3) of format() size; a
//                   device buffer (V4L2 mmap, libcamera FrameBuffer) is already
//                   converted and handed back to the driver. frame.pts_us is µs
//                   since the stream's origin (clock_origin_us()), strictly
//                   increasing, from the device timestamp where there is one.
//                   frame.index is the capture sequence number (V4L2
//                   `sequence`, libcamera `sequence`), from 0: it equals the
//                   count delivered until the device or driver loses frames,
//                   then it jumps — a consumer detects drops from index gaps.
//     Timeout     — no frame within `timeout`; the camera is still alive, call
//                   again (a stalled USB camera looks like this).
//     EndOfStream — a finite source ended (fakes without loop; real cameras
//                   never end). Sticky.
//     Error       — the camera is gone (unplugged: ENODEV; decode failure);
//                   `message` is one line naming the camera, e.g.
//                   "fake:clip.mp4: disconnected after 30 frames". Sticky until
//                   stop(); start() may then be tried again.
//   next() does not throw for device failures: losing a camera mid-take is an
//   expected event the daemon handles, not an exceptional one. next() before
//   start() or after stop() returns Error "...: not started".
// - stop() stops streaming and releases the device; idempotent, also fine on a
//   camera never started, never throws. The destructor stops.
// - description() is the stable name used as the subject of its errors
//   ("fake:clip.mp4", "v4l2:/dev/video0", "libcamera:<id>").
// Thread safety: none inside. One thread owns a Camera and makes every call;
// because next() is bounded by its timeout, that thread sees its own shutdown
// flag within one timeout, so no cross-thread wake-up is needed.
// Cost: implementations convert to BGR once per frame (YUYV->BGR, MJPEG
// decode) — that copy is the price of frames that outlive the device buffer.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "capture/clock.h"
#include "pipeline/common/frame.h"

namespace facebooth {

struct CameraFormat {
  int width = 0;
  int height = 0;
  double fps = 0;            // delivered rate, as negotiated (not as requested)
  std::string pixel_format;  // what the device sends before BGR conversion: FourCC
                             // ("YUYV", "MJPG"); fakes say "BGR3"
};

struct CameraResult {
  enum class Status { Frame, Timeout, EndOfStream, Error };
  Status status = Status::Timeout;
  Frame frame;          // valid when status == Frame
  std::string message;  // one line, when status == Error

  bool has_frame() const { return status == Status::Frame; }
  static CameraResult of(Frame f) { return {Status::Frame, std::move(f), {}}; }
  static CameraResult timeout() { return {Status::Timeout, {}, {}}; }
  static CameraResult end_of_stream() { return {Status::EndOfStream, {}, {}}; }
  static CameraResult error(std::string message) { return {Status::Error, {}, std::move(message)}; }
};

const char* to_string(CameraResult::Status s);

class Camera {
 public:
  virtual ~Camera() = default;
  Camera() = default;
  Camera(const Camera&) = delete;
  Camera& operator=(const Camera&) = delete;

  virtual void start() = 0;
  virtual CameraResult next(std::chrono::microseconds timeout) = 0;
  virtual void stop() = 0;

  virtual std::string description() const = 0;
  // Zeros before start().
  virtual CameraFormat format() const = 0;
  // steady_now_us() value that pts_us == 0 stands for (see clock.h), so frames
  // can be matched with trigger events, which are stamped on the same clock.
  // Valid after start().
  virtual int64_t clock_origin_us() const = 0;
};

// Builds a camera from a config string "<kind>:<where>[?key=value&...]", e.g.
//   "file:clip.mp4?pace=real&loop=1"                 FakeCamera (fake_camera.h)
//   "v4l2:/dev/video0?width=640&height=480&fps=30&format=yuyv"
//                                                    V4l2Camera (v4l2_camera.h)
//   "v4l2-fake:/dev/video9?unplug=30"                V4l2Camera over a
//                                                    FakeV4l2Device (fake_v4l2_device.h)
//   "libcamera:?width=1280&height=720" (first camera), "libcamera:<id>?..."
//                                                    LibcameraCamera (libcamera_camera.h)
// Opens nothing (start() does). Throws Error "<spec>: <problem>" for an
// unknown kind, key or bad value.
std::unique_ptr<Camera> make_camera(const std::string& spec);

}  // namespace facebooth
