// facebooth capture: a V4L2 webcam (UVC and the like), mmap streaming.
//
// Contract: V4l2Camera is a Camera (camera.h) over one V4L2 node, reached
// through a V4l2Device (v4l2_device.h; the kernel's by default, a
// FakeV4l2Device in tests).
// - start(): QUERYCAP (needs VIDEO_CAPTURE and STREAMING), ENUM_FMT, then
//   S_FMT with the asked format if the device offers it, else the other of
//   YUYV / MJPEG; S_PARM for the rate. format() is what G_FMT / G_PARM say
//   afterwards (a driver rounds 641x481 to 640x480 and 60 fps to 30), FourCC
//   "YUYV" or "MJPG"; fps is the asked rate if the driver has no G_PARM.
//   `buffers` mmap buffers (the driver may give fewer, at least 2) are queued,
//   then STREAMON. Errors: "v4l2:/dev/video0: no such device" (ENOENT),
//   "...: device busy (used by another program?)" (EBUSY), "...: not a video
//   capture device", "...: no streaming I/O", "...: offers neither YUYV nor
//   MJPEG (it has: GREY)", or "...: VIDIOC_X: ENAME" for the rest.
// - next(): poll() up to the timeout, DQBUF, convert to BGR (YUYV ->
//   cvtColor BT.601; MJPEG -> imdecode), QBUF the buffer back at once.
//   pts_us = buffer timestamp (CLOCK_MONOTONIC) - clock_origin_us(), forced
//   strictly increasing; a driver without monotonic timestamps gets the
//   dequeue time. index = sequence - first sequence of the stream (32-bit
//   wrap handled), so lost frames are index gaps.
//   Timeout: poll timed out, or DQBUF said EAGAIN. A frame the driver flags
//   V4L2_BUF_FLAG_ERROR, a corrupt JPEG or a short YUYV payload is skipped
//   (counted in skipped_frames(), a warning on stderr for the first and every
//   100th) and next() goes on waiting within its timeout — the index gap shows
//   it. Error (sticky): the device is gone or failed, "v4l2:/dev/video0:
//   device disconnected (ENODEV) after N frames", "...: device disconnected
//   or failed (EIO) after N frames", or "...: VIDIOC_DQBUF: <errno name> ...".
// - stop(): STREAMOFF, munmap, REQBUFS(0), close; errors ignored (an unplugged
//   device fails them all). start() may follow.
// Spec: v4l2:<device>[?width=W&height=H&fps=F&format=yuyv|mjpeg&buffers=N]
//   defaults 640x480, 30 fps, yuyv, 4 buffers (parse_v4l2_camera_spec).
// Cost: one BGR conversion per frame (cvtColor for YUYV, a JPEG decode for
// MJPEG), no copies besides; ioctls: DQBUF + QBUF per frame.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "capture/camera.h"
#include "capture/v4l2_device.h"

namespace facebooth {

struct V4l2CameraOptions {
  enum class Format { Yuyv, Mjpeg };
  std::string device = "/dev/video0";
  int width = 640;
  int height = 480;
  double fps = 30;
  Format format = Format::Yuyv;
  int buffers = 4;
};

V4l2CameraOptions parse_v4l2_camera_spec(const std::string& spec);

class V4l2Camera final : public Camera {
 public:
  explicit V4l2Camera(V4l2CameraOptions options, std::unique_ptr<V4l2Device> device = make_system_v4l2_device());
  ~V4l2Camera() override;

  void start() override;
  CameraResult next(std::chrono::microseconds timeout) override;
  void stop() override;

  std::string description() const override { return "v4l2:" + options_.device; }
  CameraFormat format() const override { return format_; }
  int64_t clock_origin_us() const override { return origin_us_; }

  const V4l2CameraOptions& options() const { return options_; }
  // Frames dequeued but not delivered (corrupt, flagged, short) this stream.
  int64_t skipped_frames() const { return skipped_; }

 private:
  struct Mapping {
    void* addr = nullptr;
    size_t length = 0;
  };

  void negotiate();
  void map_and_queue();
  // Converts the dequeued buffer; empty Mat when it must be skipped.
  cv::Mat convert(const Mapping& m, uint32_t bytesused) const;
  void skip(uint32_t sequence, const char* why);
  CameraResult fail(const std::string& problem);
  [[noreturn]] void throw_ioctl(const char* name, int rc);
  void release();

  V4l2CameraOptions options_;
  std::unique_ptr<V4l2Device> dev_;
  CameraFormat format_;
  uint32_t fourcc_ = 0;
  uint32_t bytesperline_ = 0;
  std::vector<Mapping> maps_;
  int64_t origin_us_ = 0;

  bool open_ = false;
  bool started_ = false;
  std::string error_;
  int64_t delivered_ = 0;
  int64_t skipped_ = 0;
  bool have_first_ = false;
  uint32_t last_sequence_ = 0;
  int64_t index_ = 0;
  int64_t last_pts_ = -1;
};

}  // namespace facebooth
