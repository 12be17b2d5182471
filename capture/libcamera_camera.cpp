#include "capture/libcamera_camera.h"

#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <map>
#include <mutex>
#include <stdexcept>

#include <libcamera/libcamera.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/v4l2_device.h"
#include "pipeline/common/error.h"

namespace facebooth {

namespace lc = libcamera;

struct LibcameraCamera::Impl {
  struct Mapping {
    void* addr = MAP_FAILED;
    size_t length = 0;
    size_t offset = 0;  // of the plane inside the mapping
  };

  std::unique_ptr<lc::CameraManager> manager;
  std::shared_ptr<lc::Camera> camera;
  bool acquired = false;
  bool running = false;
  std::unique_ptr<lc::CameraConfiguration> config;
  lc::Stream* stream = nullptr;
  lc::PixelFormat pixel_format;
  unsigned stride = 0;
  std::unique_ptr<lc::FrameBufferAllocator> allocator;
  std::vector<std::unique_ptr<lc::Request>> requests;
  std::map<const lc::FrameBuffer*, Mapping> maps;

  // Handed over from libcamera's thread.
  std::mutex mu;
  std::condition_variable cv;
  std::deque<lc::Request*> completed;
  bool disconnected = false;

  void on_complete(lc::Request* r) {
    if (r->status() == lc::Request::RequestCancelled) return;
    {
      std::lock_guard<std::mutex> lock(mu);
      completed.push_back(r);
    }
    cv.notify_one();
  }
  void on_disconnect() {
    {
      std::lock_guard<std::mutex> lock(mu);
      disconnected = true;
    }
    cv.notify_one();
  }

  void release() {
    if (camera) {
      if (running) camera->stop();  // completes every request as cancelled
      running = false;
      camera->requestCompleted.disconnect(this);
      camera->disconnected.disconnect(this);
    }
    requests.clear();
    for (auto& [buffer, m] : maps) {
      if (m.addr != MAP_FAILED) ::munmap(m.addr, m.length);
    }
    maps.clear();
    if (allocator && stream) allocator->free(stream);
    allocator.reset();
    config.reset();
    stream = nullptr;
    if (camera && acquired) camera->release();
    acquired = false;
    camera.reset();
    if (manager) manager->stop();
    manager.reset();
    std::lock_guard<std::mutex> lock(mu);
    completed.clear();
    disconnected = false;
  }
};

namespace {

// The first of these the stream offers is used; RGB888 is B,G,R in memory
// (DRM fourcc order is little-endian), i.e. OpenCV's BGR as it is.
const lc::PixelFormat kPreferred[] = {lc::formats::RGB888, lc::formats::BGR888, lc::formats::YUYV,
                                      lc::formats::MJPEG};

std::string fourcc_of(const lc::PixelFormat& f) {
  if (f == lc::formats::RGB888) return "RG24";
  if (f == lc::formats::BGR888) return "BG24";
  if (f == lc::formats::YUYV) return "YUYV";
  if (f == lc::formats::MJPEG) return "MJPG";
  return f.toString();
}

}  // namespace

LibcameraCamera::LibcameraCamera(LibcameraCameraOptions options) : options_(std::move(options)) {
  const auto bad = [this](const std::string& what) { throw Error(description(), what); };
  if (options_.width <= 0 || options_.height <= 0) bad("width and height must be > 0");
  if (!(options_.fps > 0) || !std::isfinite(options_.fps)) bad("fps must be > 0");
  if (options_.buffers < 2 || options_.buffers > 32) bad("buffers must be 2..32");
}

LibcameraCamera::~LibcameraCamera() { stop(); }

std::string LibcameraCamera::description() const {
  return "libcamera:" + (options_.id.empty() ? std::string("(first)") : options_.id);
}

void LibcameraCamera::start() {
  if (impl_) throw std::logic_error(description() + ": start() on a started camera");
  auto impl = std::make_unique<Impl>();
  Impl& m = *impl;
  const auto check = [this](int rc, const char* call) {
    if (rc < 0) throw Error(description(), std::string(call) + " failed: " + errno_name(-rc));
  };
  try {
    m.manager = std::make_unique<lc::CameraManager>();
    check(m.manager->start(), "CameraManager::start");
    // libcamera logs INFO lines (each configure, each start) to stderr; keep
    // the daemon's log to warnings unless LIBCAMERA_LOG_LEVELS asks for more.
    // Its categories exist only once used, so the version line at start()
    // still shows; setting the variable in the unit silences that too.
    if (!std::getenv("LIBCAMERA_LOG_LEVELS")) lc::logSetLevel("*", "WARN");
    const auto cameras = m.manager->cameras();
    m.camera = options_.id.empty() ? (cameras.empty() ? nullptr : cameras.front()) : m.manager->get(options_.id);
    if (!m.camera) {
      std::string ids;
      for (const auto& c : cameras) ids += (ids.empty() ? "" : ", ") + c->id();
      throw Error(description(), "no such camera (cameras found: " + (ids.empty() ? "none" : ids) + ")");
    }
    if (m.camera->acquire() < 0) throw Error(description(), "camera busy (acquired by another program?)");
    m.acquired = true;

    m.config = m.camera->generateConfiguration({lc::StreamRole::VideoRecording});
    if (!m.config) m.config = m.camera->generateConfiguration({lc::StreamRole::Viewfinder});
    if (!m.config || m.config->empty()) throw Error(description(), "no video configuration");
    lc::StreamConfiguration& sc = m.config->at(0);
    const auto offered = sc.formats().pixelformats();
    const lc::PixelFormat* pick = nullptr;
    for (const auto& f : kPreferred) {
      if (std::find(offered.begin(), offered.end(), f) != offered.end()) {
        pick = &f;
        break;
      }
    }
    if (!pick) throw Error(description(), "offers none of RGB888, BGR888, YUYV, MJPEG");
    sc.pixelFormat = *pick;
    sc.size = {static_cast<unsigned>(options_.width), static_cast<unsigned>(options_.height)};
    sc.bufferCount = static_cast<unsigned>(options_.buffers);
    if (m.config->validate() == lc::CameraConfiguration::Invalid) {
      throw Error(description(), "configuration " + sc.toString() + " is invalid");
    }
    if (std::find(std::begin(kPreferred), std::end(kPreferred), sc.pixelFormat) == std::end(kPreferred)) {
      throw Error(description(), "validate() chose " + sc.pixelFormat.toString() + ", which facebooth can't convert");
    }
    check(m.camera->configure(m.config.get()), "Camera::configure");
    m.stream = sc.stream();
    m.pixel_format = sc.pixelFormat;
    m.stride = sc.stride;

    m.allocator = std::make_unique<lc::FrameBufferAllocator>(m.camera);
    check(m.allocator->allocate(m.stream), "FrameBufferAllocator::allocate");
    for (const auto& buffer : m.allocator->buffers(m.stream)) {
      // Single-plane formats only (all four above); map from the fd's start so
      // the plane's offset needn't be page-aligned.
      const auto& plane = buffer->planes().front();
      Impl::Mapping map;
      map.offset = plane.offset;
      map.length = plane.offset + plane.length;
      map.addr = ::mmap(nullptr, map.length, PROT_READ, MAP_SHARED, plane.fd.get(), 0);
      if (map.addr == MAP_FAILED) throw Error(description(), "mmap of a frame buffer failed: " + errno_name(errno));
      m.maps[buffer.get()] = map;
      std::unique_ptr<lc::Request> request = m.camera->createRequest();
      if (!request) throw Error(description(), "Camera::createRequest failed");
      check(request->addBuffer(m.stream, buffer.get()), "Request::addBuffer");
      m.requests.push_back(std::move(request));
    }

    double fps = options_.fps;
    int64_t frame_us = std::llround(1e6 / fps);
    const auto& infos = m.camera->controls();
    const auto limits_info = infos.find(&lc::controls::FrameDurationLimits);
    const bool rate_control = limits_info != infos.end();
    if (rate_control) {
      const int64_t lo = limits_info->second.min().get<int64_t>(), hi = limits_info->second.max().get<int64_t>();
      if (lo > 0 && hi >= lo) frame_us = std::clamp(frame_us, lo, hi);
      fps = 1e6 / static_cast<double>(frame_us);
    }
    format_ = {static_cast<int>(sc.size.width), static_cast<int>(sc.size.height), fps, fourcc_of(sc.pixelFormat)};

    m.camera->requestCompleted.connect(&m, &Impl::on_complete);
    m.camera->disconnected.connect(&m, &Impl::on_disconnect);
    lc::ControlList controls(lc::controls::controls);
    const int64_t limits[2] = {frame_us, frame_us};
    if (rate_control) controls.set(lc::controls::FrameDurationLimits, lc::Span<const int64_t, 2>(limits));
    origin_us_ = steady_now_us();
    check(m.camera->start(&controls), "Camera::start");
    m.running = true;
    for (auto& r : m.requests) check(m.camera->queueRequest(r.get()), "Camera::queueRequest");
  } catch (...) {
    m.release();
    format_ = {};
    throw;
  }
  impl_ = std::move(impl);
  error_.clear();
  delivered_ = skipped_ = 0;
  have_first_ = false;
  last_pts_ = -1;
}

void LibcameraCamera::stop() {
  if (impl_) impl_->release();
  impl_.reset();
}

CameraResult LibcameraCamera::fail(const std::string& problem) {
  error_ = description() + ": " + problem;
  return CameraResult::error(error_);
}

CameraResult LibcameraCamera::next(std::chrono::microseconds timeout) {
  if (!impl_) return CameraResult::error(description() + ": not started");
  if (!error_.empty()) return CameraResult::error(error_);
  Impl& m = *impl_;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    lc::Request* request = nullptr;
    {
      std::unique_lock<std::mutex> lock(m.mu);
      m.cv.wait_until(lock, deadline, [&] { return m.disconnected || !m.completed.empty(); });
      if (m.disconnected) return fail("camera disconnected after " + std::to_string(delivered_) + " frames");
      if (m.completed.empty()) return CameraResult::timeout();
      request = m.completed.front();
      m.completed.pop_front();
    }
    const lc::FrameBuffer* buffer = request->findBuffer(m.stream);
    const lc::FrameMetadata& meta = buffer->metadata();
    const Impl::Mapping& map = m.maps.at(buffer);
    const uint8_t* data = static_cast<const uint8_t*>(map.addr) + map.offset;
    const unsigned used = meta.planes().empty() ? 0 : meta.planes()[0].bytesused;
    const int w = format_.width, h = format_.height;
    cv::Mat bgr;
    if (meta.status == lc::FrameMetadata::FrameSuccess) {
      void* pixels = const_cast<uint8_t*>(data);  // read-only use; cv::Mat wants void*
      if (m.pixel_format == lc::formats::RGB888) {
        cv::Mat(h, w, CV_8UC3, pixels, m.stride).copyTo(bgr);
      } else if (m.pixel_format == lc::formats::BGR888) {
        cv::cvtColor(cv::Mat(h, w, CV_8UC3, pixels, m.stride), bgr, cv::COLOR_RGB2BGR);
      } else if (m.pixel_format == lc::formats::YUYV) {
        cv::cvtColor(cv::Mat(h, w, CV_8UC2, pixels, m.stride), bgr, cv::COLOR_YUV2BGR_YUYV);
      } else if (used > 0 && used <= map.length - map.offset) {
        try {
          bgr = cv::imdecode(cv::Mat(1, static_cast<int>(used), CV_8U, pixels), cv::IMREAD_COLOR);
        } catch (const cv::Exception&) {
          bgr.release();
        }
        if (bgr.cols != w || bgr.rows != h) bgr.release();
      }
    }
    const uint32_t sequence = meta.sequence;
    const auto sensor_ns = request->metadata().get(lc::controls::SensorTimestamp);
    int64_t ts_us = static_cast<int64_t>(sensor_ns ? *sensor_ns : static_cast<int64_t>(meta.timestamp)) / 1000;
    // libcamera documents CLOCK_BOOTTIME, which is CLOCK_MONOTONIC on a box
    // that never suspends; a stamp 10 s away from now is on neither: use now.
    if (const int64_t now = steady_now_us(); std::llabs(ts_us - now) > 10'000'000) ts_us = now;
    request->reuse(lc::Request::ReuseBuffers);
    if (const int rc = m.camera->queueRequest(request); rc < 0) {
      return fail("Camera::queueRequest failed: " + errno_name(-rc));
    }
    if (!have_first_) {
      have_first_ = true;
      first_sequence_ = sequence;
    }
    if (bgr.empty()) {
      if (++skipped_ == 1 || skipped_ % 100 == 0) {
        std::fprintf(stderr, "%s: warning: frame %u skipped (%s), %lld skipped this stream\n", description().c_str(),
                     sequence, meta.status == lc::FrameMetadata::FrameSuccess ? "corrupt JPEG" : "frame error",
                     static_cast<long long>(skipped_));
      }
      if (std::chrono::steady_clock::now() >= deadline) return CameraResult::timeout();
      continue;
    }
    Frame f;
    f.image = std::move(bgr);
    f.pts_us = std::max(ts_us - origin_us_, last_pts_ + 1);
    last_pts_ = f.pts_us;
    f.index = static_cast<uint32_t>(sequence - first_sequence_);
    ++delivered_;
    return CameraResult::of(std::move(f));
  }
}

}  // namespace facebooth
