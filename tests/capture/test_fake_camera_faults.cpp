// FakeCamera fault injection: dropped frames, stalls, disconnects.
#include <catch2/catch.hpp>

#include <cstdio>
#include <vector>

#include "capture/fake_camera.h"
#include "capture_test_util.h"

using namespace facebooth;
using namespace facebooth::test;
using Status = CameraResult::Status;

namespace {

std::vector<Frame> read_all(Camera& cam) {
  std::vector<Frame> out;
  while (true) {
    CameraResult r = cam.next(1s);
    if (r.status != Status::Frame) {
      CHECK(r.status == Status::EndOfStream);
      return out;
    }
    out.push_back(std::move(r.frame));
  }
}

FakeCameraOptions fast(const std::string& source) {
  FakeCameraOptions o;
  o.source = source;
  o.pace = FakeCameraOptions::Pace::Fast;
  return o;
}

}  // namespace

TEST_CASE("Dropped frames by index show index and pts gaps of the right size") {
  TempDir tmp;
  write_image_folder(tmp.path(), 14);
  auto o = fast(tmp.str());
  o.drop = {5, 9, 10};
  FakeCamera cam(o);
  cam.start();
  const auto frames = read_all(cam);
  std::vector<int64_t> indices;
  for (const auto& f : frames) indices.push_back(f.index);
  CHECK(indices == std::vector<int64_t>{0, 1, 2, 3, 4, 6, 7, 8, 11, 12, 13});
  for (size_t i = 1; i < frames.size(); ++i) {
    const int64_t missing = frames[i].index - frames[i - 1].index - 1;
    // A gap of m lost frames is (m + 1) frame intervals.
    CHECK(frames[i].pts_us - frames[i - 1].pts_us == (missing + 1) * 40000);
    // The lost frame's content is gone too: the scene moved on.
    CHECK(pixel(frames[i]) == level(frames[i].index));
  }
}

TEST_CASE("drop_every N loses the Nth, 2Nth, ... frame") {
  TempDir tmp;
  write_image_folder(tmp.path(), 12);
  auto o = fast(tmp.str());
  o.drop_every = 4;
  FakeCamera cam(o);
  cam.start();
  std::vector<int64_t> indices;
  for (const auto& f : read_all(cam)) indices.push_back(f.index);
  CHECK(indices == std::vector<int64_t>{0, 1, 2, 4, 5, 6, 8, 9, 10});
}

TEST_CASE("A stall returns Timeout for about its length, then frames resume on time") {
  TempDir tmp;
  write_image_folder(tmp.path(), 16);
  FakeCameraOptions o;
  o.source = tmp.str();
  o.stalls = {{10, 0.5}};
  FakeCamera cam(o);
  cam.start();
  const int64_t origin = cam.clock_origin_us();
  std::vector<Frame> frames;
  std::vector<int64_t> at_us;
  int timeouts = 0;
  int64_t first_timeout_us = 0, last_timeout_us = 0;
  while (frames.size() < 16) {
    CameraResult r = cam.next(50ms);
    if (r.status == Status::Timeout) {
      ++timeouts;
      if (timeouts == 1) first_timeout_us = steady_now_us();
      last_timeout_us = steady_now_us();
      continue;
    }
    REQUIRE(r.status == Status::Frame);
    at_us.push_back(steady_now_us());
    frames.push_back(std::move(r.frame));
  }
  // Frame 10 and later are 0.5 s late; index has no gap, pts jumps by 0.5 s.
  const double gap_ms = double(at_us[10] - at_us[9]) / 1000;
  std::printf("[capture] stall 0.5 s at frame 10: %d Timeouts over %.0f ms, frames 9->10 %.1f ms apart "
              "(expected 540)\n",
              timeouts, double(last_timeout_us - first_timeout_us) / 1000 + 50, gap_ms);
  CHECK(gap_ms == Approx(540).margin(15));
  CHECK(timeouts >= 7);  // 10 unloaded; a loaded machine overruns some waits
  CHECK(timeouts <= 11);
  for (size_t i = 0; i < frames.size(); ++i) CHECK(frames[i].index == static_cast<int64_t>(i));
  CHECK(frames[10].pts_us - frames[9].pts_us == 540000);
  CHECK(frames[15].pts_us == 15 * 40000 + 500000);
  // After the stall the schedule is the old one shifted: on time again.
  // (10 ms: a scheduler slice on a loaded machine; unloaded it is < 0.2 ms.)
  for (size_t i = 10; i < frames.size(); ++i) {
    CHECK(at_us[i] >= origin + frames[i].pts_us);
    CHECK(at_us[i] - (origin + frames[i].pts_us) < 10000);
  }
}

TEST_CASE("A stall in fast mode is still real time") {
  TempDir tmp;
  write_image_folder(tmp.path(), 6);
  auto o = fast(tmp.str());
  o.stalls = {{3, 0.2}};
  FakeCamera cam(o);
  cam.start();
  int timeouts = 0;
  std::vector<int64_t> at_us;
  while (at_us.size() < 6) {
    const CameraResult r = cam.next(20ms);
    REQUIRE(r.status != Status::Error);
    if (r.status == Status::Timeout) ++timeouts;
    if (r.status == Status::Frame) at_us.push_back(steady_now_us());
  }
  CHECK(double(at_us[3] - at_us[2]) / 1000 == Approx(200).margin(30));
  CHECK(double(at_us[2] - at_us[0]) / 1000 < 20);  // fast either side of it
  CHECK(double(at_us[5] - at_us[3]) / 1000 < 20);
  CHECK(timeouts >= 5);  // ~10 unloaded; fewer when each 20 ms wait overruns
}

TEST_CASE("Disconnect gives the Error status after exactly N frames, until restarted") {
  TempDir tmp;
  write_image_folder(tmp.path(), 20);
  auto o = fast(tmp.str());
  o.disconnect_after = 7;
  o.drop = {2};  // counts frames delivered, not sequence numbers
  FakeCamera cam(o);
  cam.start();
  int delivered = 0;
  CameraResult r;
  while ((r = cam.next(1s)).status == Status::Frame) ++delivered;
  CHECK(delivered == 7);
  CHECK(r.status == Status::Error);
  const std::string expected = "fake:" + tmp.str() + ": disconnected after 7 frames";
  CHECK(r.message == expected);
  const CameraResult again = cam.next(1s);
  CHECK(again.status == Status::Error);  // sticky, like a device that is gone
  CHECK(again.message == expected);
  // Replugged: stop() and start() give a fresh stream.
  cam.stop();
  cam.start();
  CHECK(cam.next(1s).status == Status::Frame);
}

TEST_CASE("Disconnect while paced comes on the next call, not after a frame wait") {
  TempDir tmp;
  write_image_folder(tmp.path(), 5);
  FakeCameraOptions o;
  o.source = tmp.str();
  o.disconnect_after = 2;
  FakeCamera cam(o);
  cam.start();
  REQUIRE(cam.next(1s).status == Status::Frame);
  REQUIRE(cam.next(1s).status == Status::Frame);
  const auto t0 = std::chrono::steady_clock::now();
  CHECK(cam.next(1s).status == Status::Error);
  CHECK(ms_since(t0) < 5);
}
