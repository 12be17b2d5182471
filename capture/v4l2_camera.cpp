#include "capture/v4l2_camera.h"

#include <linux/videodev2.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"

namespace facebooth {

namespace {

std::string fourcc_name(uint32_t f) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((f >> (8 * i)) & 0xff);
    if (c != ' ' && c != 0) s += c;
  }
  return s;
}

}  // namespace

V4l2Camera::V4l2Camera(V4l2CameraOptions options, std::unique_ptr<V4l2Device> device)
    : options_(std::move(options)), dev_(std::move(device)) {
  const auto bad = [this](const std::string& what) { throw Error(description(), what); };
  if (options_.device.empty()) bad("no device path given");
  if (options_.width <= 0 || options_.height <= 0) bad("width and height must be > 0");
  if (!(options_.fps > 0) || !std::isfinite(options_.fps)) bad("fps must be > 0");
  if (options_.buffers < 2 || options_.buffers > 32) bad("buffers must be 2..32");
}

V4l2Camera::~V4l2Camera() { stop(); }

void V4l2Camera::throw_ioctl(const char* name, int rc) {
  throw Error(description(), std::string(name) + ": " + errno_name(-rc));
}

void V4l2Camera::negotiate() {
  v4l2_capability cap{};
  if (const int rc = dev_->ioctl(VIDIOC_QUERYCAP, &cap); rc < 0) {
    throw Error(description(), rc == -ENOTTY ? "not a V4L2 device" : "VIDIOC_QUERYCAP: " + errno_name(-rc));
  }
  const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) throw Error(description(), "not a video capture device");
  if (!(caps & V4L2_CAP_STREAMING)) throw Error(description(), "no streaming I/O");

  std::vector<uint32_t> offered;
  for (uint32_t i = 0;; ++i) {
    v4l2_fmtdesc d{};
    d.index = i;
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (dev_->ioctl(VIDIOC_ENUM_FMT, &d) < 0) break;
    offered.push_back(d.pixelformat);
  }
  const bool mjpeg_first = options_.format == V4l2CameraOptions::Format::Mjpeg;
  const uint32_t order[2] = {mjpeg_first ? V4L2_PIX_FMT_MJPEG : V4L2_PIX_FMT_YUYV,
                             mjpeg_first ? V4L2_PIX_FMT_YUYV : V4L2_PIX_FMT_MJPEG};
  v4l2_format fmt{};
  fourcc_ = 0;
  for (const uint32_t want : order) {
    if (std::find(offered.begin(), offered.end(), want) == offered.end()) continue;
    fmt = {};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = static_cast<uint32_t>(options_.width);
    fmt.fmt.pix.height = static_cast<uint32_t>(options_.height);
    fmt.fmt.pix.pixelformat = want;
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    if (const int rc = dev_->ioctl(VIDIOC_S_FMT, &fmt); rc < 0) {
      if (rc == -EBUSY) throw Error(description(), "device busy (used by another program?)");
      throw_ioctl("VIDIOC_S_FMT", rc);
    }
    // Read back rather than trust S_FMT's answer: G_FMT is the driver's state.
    if (const int rc = dev_->ioctl(VIDIOC_G_FMT, &fmt); rc < 0) throw_ioctl("VIDIOC_G_FMT", rc);
    if (fmt.fmt.pix.pixelformat == want) {
      fourcc_ = want;
      break;
    }
  }
  if (fourcc_ == 0) {
    std::string has;
    for (const uint32_t f : offered) has += (has.empty() ? "" : ", ") + fourcc_name(f);
    throw Error(description(), "offers neither YUYV nor MJPEG (it has: " + (has.empty() ? "nothing" : has) + ")");
  }
  const auto& pix = fmt.fmt.pix;
  bytesperline_ = fourcc_ == V4L2_PIX_FMT_YUYV ? std::max(pix.bytesperline, 2 * pix.width) : pix.bytesperline;

  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  // 1/fps as a fraction of thousandths keeps 29.97 (30000/1001 ~ 1000/29970).
  parm.parm.capture.timeperframe = {1000, static_cast<uint32_t>(std::lround(options_.fps * 1000))};
  dev_->ioctl(VIDIOC_S_PARM, &parm);  // drivers without frame-rate control refuse; G_PARM says
  double fps = options_.fps;
  parm = {};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (dev_->ioctl(VIDIOC_G_PARM, &parm) == 0 && parm.parm.capture.timeperframe.numerator > 0 &&
      parm.parm.capture.timeperframe.denominator > 0) {
    fps = static_cast<double>(parm.parm.capture.timeperframe.denominator) / parm.parm.capture.timeperframe.numerator;
  }
  format_ = {static_cast<int>(pix.width), static_cast<int>(pix.height), fps, fourcc_name(fourcc_)};
}

void V4l2Camera::map_and_queue() {
  v4l2_requestbuffers req{};
  req.count = static_cast<uint32_t>(options_.buffers);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (const int rc = dev_->ioctl(VIDIOC_REQBUFS, &req); rc < 0) {
    if (rc == -EBUSY) throw Error(description(), "device busy (used by another program?)");
    throw_ioctl("VIDIOC_REQBUFS", rc);
  }
  if (req.count < 2) throw Error(description(), "driver gave " + std::to_string(req.count) + " buffers, need 2");
  for (uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (const int rc = dev_->ioctl(VIDIOC_QUERYBUF, &b); rc < 0) throw_ioctl("VIDIOC_QUERYBUF", rc);
    Mapping m;
    m.length = b.length;
    if (const int rc = dev_->mmap(b.length, b.m.offset, &m.addr); rc < 0) {
      throw Error(description(), "mmap: " + errno_name(-rc));
    }
    maps_.push_back(m);
    if (const int rc = dev_->ioctl(VIDIOC_QBUF, &b); rc < 0) throw_ioctl("VIDIOC_QBUF", rc);
  }
}

void V4l2Camera::start() {
  if (started_) throw std::logic_error(description() + ": start() on a started camera");
  if (const int rc = dev_->open(options_.device); rc < 0) {
    switch (-rc) {
      case ENOENT: throw Error(description(), "no such device");
      case ENODEV: throw Error(description(), "no such device");
      case EBUSY: throw Error(description(), "device busy (used by another program?)");
      case EACCES: throw Error(description(), "permission denied (is the user in group 'video'?)");
      default: throw Error(description(), "open: " + errno_name(-rc));
    }
  }
  open_ = true;
  try {
    negotiate();
    map_and_queue();
    origin_us_ = steady_now_us();
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (const int rc = dev_->ioctl(VIDIOC_STREAMON, &type); rc < 0) throw_ioctl("VIDIOC_STREAMON", rc);
  } catch (...) {
    release();
    format_ = {};
    throw;
  }
  started_ = true;
  error_.clear();
  delivered_ = 0;
  skipped_ = 0;
  have_first_ = false;
  index_ = 0;
  last_pts_ = -1;
}

void V4l2Camera::release() {
  if (!open_) return;
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  dev_->ioctl(VIDIOC_STREAMOFF, &type);
  for (const Mapping& m : maps_) dev_->munmap(m.addr, m.length);
  maps_.clear();
  v4l2_requestbuffers req{};
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  dev_->ioctl(VIDIOC_REQBUFS, &req);
  dev_->close();
  open_ = false;
}

void V4l2Camera::stop() {
  release();
  started_ = false;
}

CameraResult V4l2Camera::fail(const std::string& problem) {
  error_ = description() + ": " + problem;
  return CameraResult::error(error_);
}

void V4l2Camera::skip(uint32_t sequence, const char* why) {
  ++skipped_;
  if (skipped_ == 1 || skipped_ % 100 == 0) {
    std::fprintf(stderr, "%s: warning: frame %u skipped (%s), %lld skipped this stream\n", description().c_str(),
                 sequence, why, static_cast<long long>(skipped_));
  }
}

cv::Mat V4l2Camera::convert(const Mapping& m, uint32_t bytesused) const {
  cv::Mat bgr;
  const int w = format_.width, h = format_.height;
  if (fourcc_ == V4L2_PIX_FMT_YUYV) {
    if (bytesused < bytesperline_ * static_cast<uint32_t>(h - 1) + 2u * static_cast<uint32_t>(w)) return {};
    const cv::Mat yuyv(h, w, CV_8UC2, m.addr, bytesperline_);
    cv::cvtColor(yuyv, bgr, cv::COLOR_YUV2BGR_YUYV);
    return bgr;
  }
  if (bytesused == 0 || bytesused > m.length) return {};
  try {
    bgr = cv::imdecode(cv::Mat(1, static_cast<int>(bytesused), CV_8U, m.addr), cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
    return {};
  }
  if (bgr.cols != w || bgr.rows != h || bgr.type() != CV_8UC3) return {};
  return bgr;
}

CameraResult V4l2Camera::next(std::chrono::microseconds timeout) {
  if (!started_) return CameraResult::error(description() + ": not started");
  if (!error_.empty()) return CameraResult::error(error_);
  using Clock = std::chrono::steady_clock;
  const Clock::time_point deadline = Clock::now() + timeout;
  while (true) {
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - Clock::now());
    const int ready = dev_->poll(std::max(left, std::chrono::milliseconds(0)));
    if (ready < 0) return fail("poll: " + errno_name(-ready));
    if (ready == 0) return CameraResult::timeout();

    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (const int rc = dev_->ioctl(VIDIOC_DQBUF, &b); rc < 0) {
      if (rc == -EAGAIN) return CameraResult::timeout();
      if (rc == -ENODEV) return fail("device disconnected (ENODEV) after " + std::to_string(delivered_) + " frames");
      // uvcvideo errors the queue (EIO) when the camera is pulled mid-stream.
      if (rc == -EIO) return fail("device disconnected or failed (EIO) after " + std::to_string(delivered_) + " frames");
      return fail("VIDIOC_DQBUF: " + errno_name(-rc) + " after " + std::to_string(delivered_) + " frames");
    }
    if (b.index >= maps_.size()) return fail("VIDIOC_DQBUF: buffer index " + std::to_string(b.index) + " out of range");
    const int64_t dequeued_at = steady_now_us();
    cv::Mat bgr;
    const bool flagged = (b.flags & V4L2_BUF_FLAG_ERROR) != 0;
    if (!flagged) bgr = convert(maps_[b.index], b.bytesused);
    // The pixels are copied out: the buffer goes back to the driver now.
    if (const int rc = dev_->ioctl(VIDIOC_QBUF, &b); rc < 0) {
      if (rc == -ENODEV) return fail("device disconnected (ENODEV) after " + std::to_string(delivered_) + " frames");
      return fail("VIDIOC_QBUF: " + errno_name(-rc));
    }

    // Sequence numbers count every frame, delivered or skipped.
    if (!have_first_) {
      have_first_ = true;
      index_ = 0;
    } else {
      index_ += static_cast<uint32_t>(b.sequence - last_sequence_);  // unsigned: survives the 32-bit wrap
    }
    last_sequence_ = b.sequence;
    if (bgr.empty()) {
      skip(b.sequence, flagged ? "driver flagged an error" : fourcc_ == V4L2_PIX_FMT_MJPEG ? "corrupt JPEG" : "short frame");
      if (Clock::now() >= deadline) return CameraResult::timeout();
      continue;
    }

    const bool monotonic =
        (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    const int64_t ts = monotonic ? int64_t(b.timestamp.tv_sec) * 1'000'000 + b.timestamp.tv_usec : dequeued_at;
    Frame f;
    f.image = std::move(bgr);
    f.pts_us = std::max(ts - origin_us_, last_pts_ + 1);
    last_pts_ = f.pts_us;
    f.index = index_;
    ++delivered_;
    return CameraResult::of(std::move(f));
  }
}

}  // namespace facebooth
