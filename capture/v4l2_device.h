// facebooth capture: the seam between V4l2Camera and the kernel.
//
// Contract: a V4l2Device is one V4L2 video node, reached only through these
// six calls, so the camera code can be run against a scripted fake
// (fake_v4l2_device.h) exactly as against /dev/videoN.
// - Every call returns 0 (or a count, for poll) on success and -errno on
//   failure — no global errno, so a fake can fail in any way a driver does.
// - open(path) opens the node non-blocking (O_RDWR | O_NONBLOCK | O_CLOEXEC):
//   DQBUF then never blocks, poll() does the waiting. -ENOENT: no such node,
//   -EBUSY / -EACCES as the kernel says. Opening an open device is a bug.
// - ioctl(request, arg) is VIDIOC_* with its struct; -ENOTTY for unknown ones.
// - mmap(length, offset, &addr) maps a buffer at QUERYBUF's m.offset
//   (PROT_READ|PROT_WRITE, MAP_SHARED); munmap undoes it.
// - poll(timeout) waits until a buffer can be dequeued or the device failed
//   (POLLIN | POLLERR): > 0 ready (DQBUF tells which), 0 timed out.
// - close() releases the node; idempotent, never fails.
// Thread safety: none; the camera's one thread makes every call.
//
// The real one: plain syscalls, not libv4l2. libv4l2 would convert exotic
// formats in user space, but it also fakes formats the device doesn't have
// (RGB3/BGR3 emulated from MJPEG at a hidden cost) — the camera must report
// what the device really sends and does its one conversion itself with
// OpenCV; YUYV and MJPEG cover every UVC webcam and the Pi's USB cameras.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace facebooth {

class V4l2Device {
 public:
  virtual ~V4l2Device() = default;
  V4l2Device() = default;
  V4l2Device(const V4l2Device&) = delete;
  V4l2Device& operator=(const V4l2Device&) = delete;

  virtual int open(const std::string& path) = 0;
  virtual int ioctl(unsigned long request, void* arg) = 0;
  virtual int mmap(size_t length, int64_t offset, void** addr) = 0;
  virtual int munmap(void* addr, size_t length) = 0;
  virtual int poll(std::chrono::milliseconds timeout) = 0;
  virtual void close() = 0;
};

// The kernel's: open(2), ioctl(2) (retried on EINTR), mmap(2), poll(2).
std::unique_ptr<V4l2Device> make_system_v4l2_device();

// "ENODEV", "EAGAIN", ... for messages (falls back to the number).
std::string errno_name(int err);

}  // namespace facebooth
