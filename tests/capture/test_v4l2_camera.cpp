// V4l2Camera (the real code) against FakeV4l2Device: negotiation, decoding,
// timestamps, sequence gaps, and every way the device fails.
#include <catch2/catch.hpp>

#include <linux/videodev2.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <thread>

#include <opencv2/core.hpp>

#include "capture/fake_v4l2_device.h"
#include "capture/v4l2_camera.h"
#include "capture_test_util.h"
#include "pipeline/common/error.h"

using namespace facebooth;
using namespace facebooth::test;
using Status = CameraResult::Status;

namespace {

struct Rig {
  FakeV4l2Device* dev;  // owned by cam
  V4l2Camera cam;
};

std::unique_ptr<Rig> rig(FakeV4l2Script script, V4l2CameraOptions o = {}) {
  auto dev = std::make_unique<FakeV4l2Device>(std::move(script));
  FakeV4l2Device* raw = dev.get();
  if (o.device == "/dev/video0") o.device = "/dev/video7";
  return std::unique_ptr<Rig>(new Rig{raw, V4l2Camera(o, std::move(dev))});
}

// A fast small stream: 320x240 at 100 fps (a frame every 10 ms) whose sensor
// waits for a buffer rather than lose a frame, so the sequences are exact
// even when this thread is descheduled on a loaded machine (frame loss for
// want of buffers has its own test).
FakeV4l2Script fast_script() {
  FakeV4l2Script s;
  s.sizes = {{320, 240}};
  s.rates = {100};
  s.lose_when_full = false;
  return s;
}
V4l2CameraOptions fast_options(V4l2CameraOptions::Format f = V4l2CameraOptions::Format::Yuyv) {
  V4l2CameraOptions o;
  o.width = 320;
  o.height = 240;
  o.fps = 100;
  o.format = f;
  return o;
}

std::string start_error(Camera& cam) {
  try {
    cam.start();
  } catch (const Error& e) {
    return e.what();
  }
  return "started";
}

double psnr_vs_pattern(const Frame& f) {
  return cv::PSNR(f.image, FakeV4l2Device::pattern(f.image.size(), f.index));
}

}  // namespace

TEST_CASE("format() reports what the driver gave, not what was asked") {
  V4l2CameraOptions o;
  o.width = 641;
  o.height = 481;
  o.fps = 60;
  auto r = rig({}, o);  // sizes 320x240, 640x480, 1280x720; 30 or 15 fps
  CHECK(r->cam.format().width == 0);  // zeros before start()
  r->cam.start();
  const CameraFormat f = r->cam.format();
  CHECK(f.width == 640);
  CHECK(f.height == 480);
  CHECK(f.fps == 30);
  CHECK(f.pixel_format == "YUYV");
  const CameraResult a = r->cam.next(1s);
  REQUIRE(a.has_frame());
  CHECK(a.frame.image.cols == 640);
  CHECK(a.frame.image.rows == 480);
  CHECK(a.frame.image.type() == CV_8UC3);
  r->cam.stop();

  o.width = 1000;
  o.height = 700;
  o.fps = 14;
  o.format = V4l2CameraOptions::Format::Mjpeg;
  auto m = rig({}, o);
  m->cam.start();
  CHECK(m->cam.format().width == 1280);
  CHECK(m->cam.format().height == 720);
  CHECK(m->cam.format().fps == 15);
  CHECK(m->cam.format().pixel_format == "MJPG");
}

TEST_CASE("A format the device lacks falls back to the other, neither is an Error listing what it has") {
  FakeV4l2Script only_mjpeg = fast_script();
  only_mjpeg.formats = {V4L2_PIX_FMT_MJPEG};
  auto r = rig(only_mjpeg, fast_options(V4l2CameraOptions::Format::Yuyv));
  r->cam.start();
  CHECK(r->cam.format().pixel_format == "MJPG");
  CHECK(r->cam.next(1s).has_frame());

  FakeV4l2Script grey = fast_script();
  grey.formats = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y16};
  auto g = rig(grey, fast_options());
  CHECK(start_error(g->cam) == "v4l2:/dev/video7: offers neither YUYV nor MJPEG (it has: GREY, Y16)");
  CHECK_FALSE(g->dev->is_open());  // a failed start releases the device
}

TEST_CASE("YUYV and MJPEG frames decode to the generated pattern's colours") {
  for (const auto format : {V4l2CameraOptions::Format::Yuyv, V4l2CameraOptions::Format::Mjpeg}) {
    const bool yuyv = format == V4l2CameraOptions::Format::Yuyv;
    FakeV4l2Script s = fast_script();
    s.stride_pad = yuyv ? 64 : 0;  // lines longer than 2 * width, as some drivers pad
    auto r = rig(s, fast_options(format));
    r->cam.start();
    double worst = 1e9, worst_mean_error = 0;
    for (int i = 0; i < 6; ++i) {
      const CameraResult res = r->cam.next(1s);
      REQUIRE(res.has_frame());
      worst = std::min(worst, psnr_vs_pattern(res.frame));
      cv::Mat diff;
      cv::absdiff(res.frame.image, FakeV4l2Device::pattern(res.frame.image.size(), res.frame.index), diff);
      const cv::Scalar m = cv::mean(diff);
      worst_mean_error = std::max(worst_mean_error, (m[0] + m[1] + m[2]) / 3);
    }
    std::printf("[capture] v4l2 %s 320x240: worst PSNR %.1f dB, worst mean |error| %.2f levels over 6 frames\n",
                yuyv ? "YUYV" : "MJPEG", worst, worst_mean_error);
    CHECK(worst > (yuyv ? 38 : 34));
    CHECK(worst_mean_error < (yuyv ? 1.5 : 2.5));
    // A different frame of the moving pattern is far off: the check has teeth.
    const CameraResult res = r->cam.next(1s);
    REQUIRE(res.has_frame());
    CHECK(cv::PSNR(res.frame.image, FakeV4l2Device::pattern(res.frame.image.size(), res.frame.index + 5)) < 25);
  }
}

TEST_CASE("pts come from the buffer timestamps: strictly increasing, one frame interval apart") {
  auto r = rig(fast_script(), fast_options());
  const int64_t before = steady_now_us();
  r->cam.start();
  const int64_t origin = r->cam.clock_origin_us();
  CHECK(origin >= before);
  std::vector<Frame> frames;
  for (int i = 0; i < 12; ++i) {
    CameraResult res = r->cam.next(1s);
    REQUIRE(res.has_frame());
    frames.push_back(std::move(res.frame));
  }
  // The fake exposes frame s at STREAMON + (s + 1) * 10 ms; origin is just
  // before STREAMON.
  CHECK(frames[0].pts_us >= 10000);
  CHECK(frames[0].pts_us < 15000);
  for (size_t i = 0; i < frames.size(); ++i) {
    CHECK(frames[i].index == static_cast<int64_t>(i));
    if (i > 0) CHECK(frames[i].pts_us - frames[i - 1].pts_us == 10000);
  }
  // pts is on the steady clock: frame 11 was exposed before we read it.
  CHECK(origin + frames.back().pts_us <= steady_now_us());
}

TEST_CASE("Dropped sequence numbers become index gaps, the content is the sequence's") {
  FakeV4l2Script s = fast_script();
  s.drop = {3, 4, 7};
  auto r = rig(s, fast_options());
  r->cam.start();
  std::vector<int64_t> indices;
  std::vector<int64_t> pts;
  for (int i = 0; i < 8; ++i) {
    const CameraResult res = r->cam.next(1s);
    REQUIRE(res.has_frame());
    indices.push_back(res.frame.index);
    pts.push_back(res.frame.pts_us);
    CHECK(psnr_vs_pattern(res.frame) > 38);
  }
  CHECK(indices == std::vector<int64_t>{0, 1, 2, 5, 6, 8, 9, 10});
  CHECK(pts[3] - pts[2] == 30000);  // two lost frames: three intervals
  CHECK(pts[5] - pts[4] == 20000);
  CHECK(r->dev->lost_sequences().empty());
}

TEST_CASE("A consumer too slow for its buffers loses frames: index and pts gaps of exactly those") {
  FakeV4l2Script s = fast_script();
  s.lose_when_full = true;  // a driver's behaviour
  auto r = rig(s, fast_options());  // 4 buffers: 40 ms of slack at 100 fps
  r->cam.start();
  std::vector<Frame> frames;
  for (int i = 0; i < 14; ++i) {
    if (i == 2) std::this_thread::sleep_for(std::chrono::milliseconds(120));  // busy elsewhere
    CameraResult res = r->cam.next(1s);
    REQUIRE(res.has_frame());
    frames.push_back(std::move(res.frame));
  }
  std::vector<int64_t> missing;
  for (size_t i = 1; i < frames.size(); ++i) {
    for (int64_t k = frames[i - 1].index + 1; k < frames[i].index; ++k) missing.push_back(k);
    CHECK(frames[i].pts_us - frames[i - 1].pts_us == 10000 * (frames[i].index - frames[i - 1].index));
  }
  std::vector<int64_t> lost;
  for (const int64_t k : r->dev->lost_sequences()) {
    if (k < frames.back().index) lost.push_back(k);
  }
  std::printf("[capture] v4l2 slow consumer (120 ms away, 4 buffers at 100 fps): %zu frames lost, indices %lld..%lld\n",
              missing.size(), static_cast<long long>(frames.front().index), static_cast<long long>(frames.back().index));
  CHECK(missing == lost);
  CHECK(missing.size() >= 6);  // 12 frames were due, 4 buffers held some
}

TEST_CASE("EAGAIN from DQBUF is a Timeout, the next call gets the frame") {
  FakeV4l2Script s = fast_script();
  s.eagain = {2};
  auto r = rig(s, fast_options());
  r->cam.start();
  std::vector<std::string> got;
  for (int i = 0; i < 5; ++i) {
    const CameraResult res = r->cam.next(1s);
    got.push_back(res.has_frame() ? std::to_string(res.frame.index) : to_string(res.status));
  }
  CHECK(got == std::vector<std::string>{"0", "1", "timeout", "2", "3"});
}

TEST_CASE("No frame within the timeout is a Timeout after about the timeout") {
  FakeV4l2Script s = fast_script();
  s.rates = {15};  // the first frame comes 67 ms after STREAMON
  V4l2CameraOptions o = fast_options();
  o.fps = 15;
  auto r = rig(s, o);
  r->cam.start();
  const auto t0 = std::chrono::steady_clock::now();
  CHECK(r->cam.next(20ms).status == Status::Timeout);
  const double ms = ms_since(t0);
  CHECK(ms >= 19);
  CHECK(ms < 45);
  CHECK(r->cam.next(1s).has_frame());
}

TEST_CASE("ENODEV mid-stream: exactly N frames, then a sticky Error naming the device") {
  FakeV4l2Script s = fast_script();
  s.unplug_after = 5;
  auto r = rig(s, fast_options());
  r->cam.start();
  int frames = 0;
  CameraResult res;
  while ((res = r->cam.next(1s)).has_frame()) ++frames;
  CHECK(frames == 5);
  CHECK(res.status == Status::Error);
  CHECK(res.message == "v4l2:/dev/video7: device disconnected (ENODEV) after 5 frames");
  const auto t0 = std::chrono::steady_clock::now();
  const CameraResult again = r->cam.next(1s);
  CHECK(ms_since(t0) < 5);  // sticky, at once
  CHECK(again.message == res.message);
  r->cam.stop();  // on a dead device: no throw, everything released
  CHECK(r->dev->mapped() == 0);
  CHECK_FALSE(r->dev->is_open());
  // The node is gone until the camera is plugged back in.
  CHECK(start_error(r->cam) == "v4l2:/dev/video7: no such device");
  r->dev->replug();
  r->cam.start();
  const CameraResult back = r->cam.next(1s);
  REQUIRE(back.has_frame());
  CHECK(back.frame.index == 0);
}

TEST_CASE("uvcvideo's EIO on unplug is an Error too, after exactly N frames") {
  FakeV4l2Script s = fast_script();
  s.unplug_after = 2;
  s.unplug_error = EIO;
  auto r = rig(s, fast_options(V4l2CameraOptions::Format::Mjpeg));
  r->cam.start();
  CHECK(r->cam.next(1s).has_frame());
  CHECK(r->cam.next(1s).has_frame());
  const CameraResult e = r->cam.next(1s);
  CHECK(e.status == Status::Error);
  CHECK(e.message == "v4l2:/dev/video7: device disconnected or failed (EIO) after 2 frames");
}

TEST_CASE("Opening fails like a real device: EBUSY, ENOENT, wrong capabilities") {
  FakeV4l2Script busy = fast_script();
  busy.open_error = EBUSY;
  CHECK(start_error(rig(busy, fast_options())->cam) == "v4l2:/dev/video7: device busy (used by another program?)");
  FakeV4l2Script gone = fast_script();
  gone.open_error = ENOENT;
  CHECK(start_error(rig(gone, fast_options())->cam) == "v4l2:/dev/video7: no such device");
  FakeV4l2Script meta = fast_script();
  meta.capabilities = V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING;  // a UVC metadata node
  auto m = rig(meta, fast_options());
  CHECK(start_error(m->cam) == "v4l2:/dev/video7: not a video capture device");
  CHECK_FALSE(m->dev->is_open());
  FakeV4l2Script read_only = fast_script();
  read_only.capabilities = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_READWRITE;
  CHECK(start_error(rig(read_only, fast_options())->cam) == "v4l2:/dev/video7: no streaming I/O");
  auto idle = rig(fast_script(), fast_options());
  CHECK(idle->cam.next(1s).message == "v4l2:/dev/video7: not started");
}

TEST_CASE("A corrupt JPEG is skipped and counted, not a crash") {
  FakeV4l2Script s = fast_script();
  s.corrupt = {2, 3};
  auto r = rig(s, fast_options(V4l2CameraOptions::Format::Mjpeg));
  r->cam.start();
  std::vector<int64_t> indices;
  for (int i = 0; i < 4; ++i) {
    const CameraResult res = r->cam.next(1s);
    REQUIRE(res.has_frame());
    indices.push_back(res.frame.index);
  }
  CHECK(indices == std::vector<int64_t>{0, 1, 4, 5});
  CHECK(r->cam.skipped_frames() == 2);
}

TEST_CASE("stop() releases everything, start() again streams from index 0") {
  auto r = rig(fast_script(), fast_options());
  for (int round = 0; round < 3; ++round) {
    r->cam.start();
    CHECK(r->dev->streaming());
    CHECK(r->dev->mapped() == 4);
    int64_t last_index = -1, first_pts = -1;
    for (int i = 0; i < 4; ++i) {
      const CameraResult res = r->cam.next(1s);
      REQUIRE(res.has_frame());
      if (i == 0) first_pts = res.frame.pts_us;
      last_index = res.frame.index;
    }
    CHECK(last_index == 3);
    CHECK(first_pts < 12000);  // pts count from the new stream's origin
    r->cam.stop();
    r->cam.stop();  // idempotent
    CHECK(r->dev->mapped() == 0);
    CHECK_FALSE(r->dev->is_open());
    CHECK(r->cam.next(1s).status == Status::Error);
  }
  CHECK(r->dev->opens() == 3);
}

TEST_CASE("make_camera builds a V4L2 camera over the fake device from a v4l2-fake: spec") {
  auto cam = make_camera("v4l2-fake:/dev/video9?width=320&height=240&fps=100&rates=100&unplug=3&drop=1");
  CHECK(cam->description() == "v4l2:/dev/video9");
  cam->start();
  std::vector<int64_t> indices;
  CameraResult res;
  while ((res = cam->next(1s)).has_frame()) indices.push_back(res.frame.index);
  CHECK(indices == std::vector<int64_t>{0, 2, 3});
  CHECK(res.message == "v4l2:/dev/video9: device disconnected (ENODEV) after 3 frames");
  // A real node that isn't there: created fine, start() says so.
  auto real = make_camera("v4l2:/dev/video-facebooth-none?format=mjpeg");
  CHECK(start_error(*real) == "v4l2:/dev/video-facebooth-none: no such device");
}
