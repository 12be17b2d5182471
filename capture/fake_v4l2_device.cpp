#include "capture/fake_v4l2_device.h"

#include <linux/videodev2.h>
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "capture/clock.h"

namespace facebooth {

namespace {

constexpr int64_t kPage = 4096;

void copy_string(uint8_t* dst, size_t n, const char* src) {
  std::strncpy(reinterpret_cast<char*>(dst), src, n - 1);
  dst[n - 1] = 0;
}

// BT.601 limited range, the YCbCr V4L2 means by YUYV with default
// quantisation, and the one OpenCV's YUV2BGR_YUYV decodes.
void to_yuyv(const cv::Mat& bgr, uint8_t* out, int stride) {
  for (int y = 0; y < bgr.rows; ++y) {
    const auto* p = bgr.ptr<cv::Vec3b>(y);
    uint8_t* o = out + static_cast<ptrdiff_t>(y) * stride;
    for (int x = 0; x + 1 < bgr.cols; x += 2) {
      double cb = 0, cr = 0;
      for (int k = 0; k < 2; ++k) {
        const double b = p[x + k][0], g = p[x + k][1], r = p[x + k][2];
        const double luma = 16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255;
        o[2 * (x + k)] = static_cast<uint8_t>(std::clamp(std::lround(luma), 16L, 235L));
        cb += 128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255;
        cr += 128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255;
      }
      o[2 * x + 1] = static_cast<uint8_t>(std::clamp(std::lround(cb / 2), 16L, 240L));
      o[2 * x + 3] = static_cast<uint8_t>(std::clamp(std::lround(cr / 2), 16L, 240L));
    }
  }
}

}  // namespace

FakeV4l2Device::FakeV4l2Device(FakeV4l2Script script) : script_(std::move(script)) {
  if (script_.formats.empty()) script_.formats = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG};
  if (script_.capabilities == 0) script_.capabilities = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
  if (script_.sizes.empty()) script_.sizes = {{640, 480}};
  if (script_.rates.empty()) script_.rates = {30};
  pixelformat_ = script_.formats.front();
  width_ = script_.sizes.front().first;
  height_ = script_.sizes.front().second;
  rate_ = script_.rates.front();
}

FakeV4l2Device::~FakeV4l2Device() { close(); }

cv::Mat FakeV4l2Device::pattern(cv::Size size, int64_t sequence) {
  // Separable: one sine per column and per row, so a frame costs W + H sines
  // (the fake must keep up with 100 fps even under a sanitizer).
  cv::Mat img(size, CV_8UC3);
  const double phase = 0.15 * static_cast<double>(sequence);
  std::vector<uint8_t> blue(size.width), green(size.height);
  for (int x = 0; x < size.width; ++x) {
    blue[x] = static_cast<uint8_t>(128 + 90 * std::sin(6.2832 * x / size.width + phase));
  }
  for (int y = 0; y < size.height; ++y) {
    green[y] = static_cast<uint8_t>(128 + 90 * std::cos(6.2832 * y / size.height - phase));
  }
  for (int y = 0; y < size.height; ++y) {
    auto* p = img.ptr<cv::Vec3b>(y);
    for (int x = 0; x < size.width; ++x) {
      const int red = 40 + 85 * x / size.width + 85 * y / size.height;
      p[x] = {blue[x], green[y], static_cast<uint8_t>(red)};
    }
  }
  return img;
}

int FakeV4l2Device::open(const std::string&) {
  if (open_) std::abort();  // the contract: opening an open device is a bug
  if (unplugged_) return -ENOENT;
  if (script_.open_error != 0) return -script_.open_error;
  open_ = true;
  ++opens_;
  return 0;
}

void FakeV4l2Device::close() {
  // Closing frees everything, mapped or not (the kernel would keep mapped
  // memory alive until munmap; the fake just forgets).
  open_ = false;
  streaming_ = false;
  queued_.clear();
  done_.clear();
  buffers_.clear();
}

int FakeV4l2Device::mapped() const {
  int n = 0;
  for (const auto& b : buffers_) n += b.maps;
  return n;
}

uint32_t FakeV4l2Device::fourcc() const { return pixelformat_; }

bool FakeV4l2Device::listed(const std::vector<int64_t>& list, int64_t s) const {
  return std::find(list.begin(), list.end(), s) != list.end();
}

int64_t FakeV4l2Device::due_us(int64_t sequence) const {
  return t0_us_ + std::llround(static_cast<double>(sequence + 1) * 1e6 / rate_);
}

void FakeV4l2Device::fill(Buffer& b, int64_t sequence) {
  const cv::Mat img = pattern({width_, height_}, sequence);
  b.sequence = static_cast<uint32_t>(sequence);
  b.timestamp_us = due_us(sequence);
  if (pixelformat_ == V4L2_PIX_FMT_YUYV) {
    to_yuyv(img, b.memory.data(), 2 * width_ + script_.stride_pad);
    b.bytesused = static_cast<uint32_t>((2 * width_ + script_.stride_pad) * height_);
    return;
  }
  std::vector<uint8_t> jpeg;
  cv::imencode(".jpg", img, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90});
  if (listed(script_.corrupt, sequence)) {
    for (size_t i = 0; i < jpeg.size(); ++i) jpeg[i] = static_cast<uint8_t>(i * 7919 % 251);
  }
  const size_t n = std::min(jpeg.size(), b.memory.size());
  std::memcpy(b.memory.data(), jpeg.data(), n);
  b.bytesused = static_cast<uint32_t>(n);
}

void FakeV4l2Device::advance() {
  if (!streaming_ || unplugged_) return;
  if (script_.unplug_after >= 0 && dequeued_ >= script_.unplug_after) {
    unplugged_ = true;
    return;
  }
  const int64_t now = steady_now_us();
  while (due_us(sequence_) <= now) {
    if (queued_.empty() && !script_.lose_when_full && !listed(script_.drop, sequence_)) return;
    const int64_t s = sequence_++;
    if (listed(script_.drop, s)) continue;
    if (queued_.empty()) {
      lost_.push_back(s);
      continue;
    }
    const uint32_t i = queued_.front();
    queued_.pop_front();
    fill(buffers_[i], s);
    done_.push_back(i);
  }
}

int FakeV4l2Device::poll(std::chrono::milliseconds timeout) {
  const int64_t deadline = steady_now_us() + std::chrono::microseconds(timeout).count();
  while (true) {
    if (unplugged_ || !streaming_) return 1;  // POLLERR
    advance();
    if (unplugged_ || !done_.empty()) return 1;
    const int64_t wake = std::min(deadline, due_us(sequence_));
    if (steady_now_us() >= deadline) return 0;
    std::this_thread::sleep_until(from_steady_us(wake));
  }
}

int FakeV4l2Device::mmap(size_t length, int64_t offset, void** addr) {
  if (!open_) return -EBADF;
  for (auto& b : buffers_) {
    if (b.offset == offset) {
      if (length != b.memory.size()) return -EINVAL;
      ++b.maps;
      *addr = b.memory.data();
      return 0;
    }
  }
  return -EINVAL;
}

int FakeV4l2Device::munmap(void* addr, size_t length) {
  for (auto& b : buffers_) {
    if (b.memory.data() == addr && b.memory.size() == length && b.maps > 0) {
      --b.maps;
      return 0;
    }
  }
  // After close() the fake forgot the buffers; the real munmap would succeed.
  return buffers_.empty() ? 0 : -EINVAL;
}

int FakeV4l2Device::set_format(void* arg) {
  auto* f = static_cast<v4l2_format*>(arg);
  if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
  if (streaming_ || !buffers_.empty()) return -EBUSY;
  const auto& want = f->fmt.pix;
  const bool have = std::find(script_.formats.begin(), script_.formats.end(), want.pixelformat) !=
                    script_.formats.end();
  pixelformat_ = have ? want.pixelformat : script_.formats.front();
  const auto cost = [&](const std::pair<int, int>& s) {
    return std::abs(s.first - static_cast<int>(want.width)) + std::abs(s.second - static_cast<int>(want.height));
  };
  const auto best = std::min_element(script_.sizes.begin(), script_.sizes.end(),
                                     [&](const auto& a, const auto& b) { return cost(a) < cost(b); });
  width_ = best->first;
  height_ = best->second;
  return 0;
}

int FakeV4l2Device::set_parm(void* arg) {
  auto* p = static_cast<v4l2_streamparm*>(arg);
  if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
  const auto& tpf = p->parm.capture.timeperframe;
  if (tpf.numerator > 0 && tpf.denominator > 0) {
    const double want = static_cast<double>(tpf.denominator) / tpf.numerator;
    rate_ = *std::min_element(script_.rates.begin(), script_.rates.end(),
                              [&](int a, int b) { return std::abs(a - want) < std::abs(b - want); });
  }
  return 0;
}

int FakeV4l2Device::reqbufs(void* arg) {
  auto* r = static_cast<v4l2_requestbuffers*>(arg);
  if (r->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r->memory != V4L2_MEMORY_MMAP) return -EINVAL;
  if (streaming_) return -EBUSY;
  if (mapped() > 0) return -EBUSY;
  buffers_.clear();
  queued_.clear();
  done_.clear();
  const uint32_t n = std::min(r->count, script_.max_buffers);
  const size_t size = static_cast<size_t>((2 * width_ + script_.stride_pad) * height_);
  const size_t pages = (size + kPage - 1) / kPage * kPage;
  for (uint32_t i = 0; i < n; ++i) {
    Buffer b;
    b.memory.assign(pages, 0);
    b.offset = static_cast<int64_t>(i) * static_cast<int64_t>(pages);
    buffers_.push_back(std::move(b));
  }
  r->count = n;
  return 0;
}

int FakeV4l2Device::dqbuf(void* arg) {
  auto* b = static_cast<v4l2_buffer*>(arg);
  if (unplugged_) return -script_.unplug_error;
  if (!streaming_) return -EINVAL;
  advance();
  if (unplugged_) return -script_.unplug_error;
  if (done_.empty()) return -EAGAIN;
  Buffer& buf = buffers_[done_.front()];
  if (listed(script_.eagain, buf.sequence) && !listed(eagain_done_, buf.sequence)) {
    eagain_done_.push_back(buf.sequence);
    return -EAGAIN;
  }
  b->index = done_.front();
  done_.pop_front();
  buf.queued = false;
  b->bytesused = buf.bytesused;
  b->sequence = buf.sequence;
  b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_MAPPED | V4L2_BUF_FLAG_DONE;
  b->field = V4L2_FIELD_NONE;
  b->timestamp.tv_sec = buf.timestamp_us / 1'000'000;
  b->timestamp.tv_usec = buf.timestamp_us % 1'000'000;
  b->length = static_cast<uint32_t>(buf.memory.size());
  b->m.offset = static_cast<uint32_t>(buf.offset);
  ++dequeued_;
  return 0;
}

int FakeV4l2Device::ioctl(unsigned long request, void* arg) {
  if (!open_) return -EBADF;
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* c = static_cast<v4l2_capability*>(arg);
      std::memset(c, 0, sizeof *c);
      copy_string(c->driver, sizeof c->driver, "fake");
      copy_string(c->card, sizeof c->card, "facebooth fake camera");
      copy_string(c->bus_info, sizeof c->bus_info, "platform:fake");
      c->device_caps = script_.capabilities;
      c->capabilities = script_.capabilities | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* d = static_cast<v4l2_fmtdesc*>(arg);
      if (d->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || d->index >= script_.formats.size()) return -EINVAL;
      d->pixelformat = script_.formats[d->index];
      d->flags = d->pixelformat == V4L2_PIX_FMT_MJPEG ? V4L2_FMT_FLAG_COMPRESSED : 0;
      copy_string(d->description, sizeof d->description, d->flags ? "Motion-JPEG" : "uncompressed");
      return 0;
    }
    case VIDIOC_S_FMT: {
      if (const int r = set_format(arg); r != 0) return r;
      [[fallthrough]];
    }
    case VIDIOC_G_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
      auto& p = f->fmt.pix;
      p.width = static_cast<uint32_t>(width_);
      p.height = static_cast<uint32_t>(height_);
      p.pixelformat = pixelformat_;
      p.field = V4L2_FIELD_NONE;
      p.bytesperline = pixelformat_ == V4L2_PIX_FMT_YUYV ? static_cast<uint32_t>(2 * width_ + script_.stride_pad) : 0;
      p.sizeimage = static_cast<uint32_t>((2 * width_ + script_.stride_pad) * height_);
      p.colorspace = V4L2_COLORSPACE_SRGB;
      return 0;
    }
    case VIDIOC_S_PARM: {
      if (const int r = set_parm(arg); r != 0) return r;
      [[fallthrough]];
    }
    case VIDIOC_G_PARM: {
      auto* p = static_cast<v4l2_streamparm*>(arg);
      if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
      p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      p->parm.capture.timeperframe = {1, static_cast<uint32_t>(rate_)};
      return 0;
    }
    case VIDIOC_REQBUFS: return reqbufs(arg);
    case VIDIOC_QUERYBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->index >= buffers_.size()) return -EINVAL;
      const Buffer& buf = buffers_[b->index];
      b->memory = V4L2_MEMORY_MMAP;
      b->length = static_cast<uint32_t>(buf.memory.size());
      b->m.offset = static_cast<uint32_t>(buf.offset);
      b->flags = (buf.maps ? V4L2_BUF_FLAG_MAPPED : 0) | (buf.queued ? V4L2_BUF_FLAG_QUEUED : 0);
      return 0;
    }
    case VIDIOC_QBUF: {
      if (unplugged_) return -ENODEV;
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP || b->index >= buffers_.size()) {
        return -EINVAL;
      }
      Buffer& buf = buffers_[b->index];
      if (buf.queued) return -EINVAL;
      buf.queued = true;
      queued_.push_back(b->index);
      return 0;
    }
    case VIDIOC_DQBUF: return dqbuf(arg);
    case VIDIOC_STREAMON: {
      if (unplugged_) return -ENODEV;
      if (buffers_.empty()) return -EINVAL;
      if (streaming_) return 0;
      streaming_ = true;
      t0_us_ = steady_now_us();
      sequence_ = 0;
      dequeued_ = 0;
      eagain_done_.clear();
      return 0;
    }
    case VIDIOC_STREAMOFF: {
      if (unplugged_) return -ENODEV;
      streaming_ = false;
      queued_.clear();
      done_.clear();
      for (auto& b : buffers_) b.queued = false;
      return 0;
    }
    default: return -ENOTTY;
  }
}

}  // namespace facebooth
