// facebooth capture: a scripted V4L2 device, for running V4l2Camera without one.
//
// Contract: FakeV4l2Device is a V4l2Device (v4l2_device.h) that answers the
// ioctls a streaming capture client uses — QUERYCAP, ENUM_FMT, S_FMT/G_FMT,
// S_PARM/G_PARM, REQBUFS, QUERYBUF, QBUF, DQBUF, STREAMON/STREAMOFF — the way
// a UVC driver does, and -ENOTTY for the rest.
// - Formats: it offers `formats` (FourCCs, in ENUM_FMT order). S_FMT picks the
//   nearest of `sizes` (least |dw| + |dh|) and, for a format it lacks, its
//   first one — as a driver does — so the client must read back what it got.
//   S_PARM picks the nearest of `rates` (fps); G_PARM says timeperframe 1/fps.
//   bytesperline = 2 * width + stride_pad for YUYV; MJPEG frames are JPEGs of
//   variable bytesused.
// - Sensor: after STREAMON, frame s (sequence s from 0) is exposed at
//   t0 + (s + 1) / fps, t0 being STREAMON on CLOCK_MONOTONIC, and stamped with
//   that time (V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC). Its content is
//   pattern(size, s) (below), YUYV BT.601 limited range (what OpenCV's
//   COLOR_YUV2BGR_YUYV assumes) or JPEG quality 90. Exposed frames fill queued
//   buffers in order; with no buffer queued the frame is lost, as in a driver
//   (lost_sequences()) — unless lose_when_full is false: then the sensor
//   waits for a buffer and the frame keeps its scheduled timestamp, so tests
//   are exact however late their thread runs. poll() sleeps until a frame is
//   due (real time) — tests pick a high fps.
// - Faults (all by sequence number or count, so tests are exact):
//   open_error      open() fails with it (EBUSY, ENOENT, EACCES).
//   capabilities    what QUERYCAP says (drop V4L2_CAP_STREAMING etc.).
//   drop            sequences the sensor loses: never delivered, the next
//                   frame shows the gap.
//   eagain          DQBUF says -EAGAIN once before delivering these sequences
//                   (poll already said ready: a racing driver).
//   corrupt         MJPEG payloads of these sequences are garbage.
//   unplug_after    N >= 0: after N frames dequeued in a stream, the device is
//                   gone: poll() is ready at once, DQBUF says -unplug_error
//                   (ENODEV by default), QBUF/STREAMOFF -ENODEV, and open()
//                   says -ENOENT until replug().
// - Checks a driver makes: REQBUFS(0) with buffers still mapped is -EBUSY;
//   S_FMT/REQBUFS while streaming is -EBUSY; QBUF of a queued buffer -EINVAL;
//   mmap must match a QUERYBUF offset and length.
// Thread safety: none (one camera thread); the inspectors are for the test
// thread between camera calls.
// Spec (make_camera, for the daemon's tests): a V4l2Camera over this fake,
//   v4l2-fake:<name>?<v4l2: keys>&offer=yuyv,mjpeg&rates=30,15&unplug=N
//             &drop=<s>,..&eagain=<s>,..&corrupt=<s>,..&open_error=busy|noent
//   its description() and errors say "v4l2:<name>".
#pragma once

#include <cerrno>
#include <cstdint>
#include <deque>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/camera.h"
#include "capture/v4l2_device.h"

namespace facebooth {

struct FakeV4l2Script {
  std::vector<uint32_t> formats;                // FourCCs; default YUYV, MJPG
  std::vector<std::pair<int, int>> sizes = {{320, 240}, {640, 480}, {1280, 720}};
  std::vector<int> rates = {30, 15};
  int stride_pad = 0;
  uint32_t max_buffers = 8;
  bool lose_when_full = true;

  int open_error = 0;
  uint32_t capabilities = 0;  // 0: VIDEO_CAPTURE | STREAMING
  std::vector<int64_t> drop;
  std::vector<int64_t> eagain;
  std::vector<int64_t> corrupt;
  int64_t unplug_after = -1;
  int unplug_error = ENODEV;  // uvcvideo's DQBUF may say EIO (5) instead
};

class FakeV4l2Device final : public V4l2Device {
 public:
  explicit FakeV4l2Device(FakeV4l2Script script = {});
  ~FakeV4l2Device() override;

  int open(const std::string& path) override;
  int ioctl(unsigned long request, void* arg) override;
  int mmap(size_t length, int64_t offset, void** addr) override;
  int munmap(void* addr, size_t length) override;
  int poll(std::chrono::milliseconds timeout) override;
  void close() override;

  // The scene: a smooth moving colour pattern (low chroma detail, so YUYV's
  // 4:2:2 subsampling costs little), different for every sequence number.
  static cv::Mat pattern(cv::Size size, int64_t sequence);

  // Inspectors for tests.
  bool is_open() const { return open_; }
  bool streaming() const { return streaming_; }
  int mapped() const;                       // buffers mapped now
  // Frames lost for want of a queued buffer, by sequence.
  const std::vector<int64_t>& lost_sequences() const { return lost_; }
  int opens() const { return opens_; }
  void replug() { unplugged_ = false; }

 private:
  struct Buffer {
    std::vector<uint8_t> memory;
    int64_t offset = 0;
    int maps = 0;
    bool queued = false;  // with the driver (queued or done)
    uint32_t bytesused = 0;
    uint32_t sequence = 0;
    int64_t timestamp_us = 0;
  };

  int64_t due_us(int64_t sequence) const;
  void advance();  // exposes every frame due by now
  void fill(Buffer& b, int64_t sequence);
  bool listed(const std::vector<int64_t>& list, int64_t s) const;
  int set_format(void* arg);
  int set_parm(void* arg);
  int reqbufs(void* arg);
  int dqbuf(void* arg);
  uint32_t fourcc() const;

  FakeV4l2Script script_;
  bool open_ = false;
  bool unplugged_ = false;
  int opens_ = 0;
  uint32_t pixelformat_;
  int width_, height_, rate_;
  std::vector<Buffer> buffers_;
  std::deque<uint32_t> queued_, done_;  // buffer indices
  bool streaming_ = false;
  int64_t t0_us_ = 0;
  int64_t sequence_ = 0;  // next frame the sensor exposes
  int64_t dequeued_ = 0;  // this stream
  std::vector<int64_t> lost_;
  std::vector<int64_t> eagain_done_;
};

std::unique_ptr<Camera> make_fake_v4l2_camera(const std::string& spec);

}  // namespace facebooth
