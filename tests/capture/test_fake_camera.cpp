// FakeCamera: pacing, fast mode, looping, end of stream, start errors.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <opencv2/videoio.hpp>

#include "capture/fake_camera.h"
#include "capture_test_util.h"
#include "pipeline/common/error.h"

using namespace facebooth;
using namespace facebooth::test;
using Status = CameraResult::Status;

namespace {

FakeCameraOptions options_for(const std::string& source, FakeCameraOptions::Pace pace) {
  FakeCameraOptions o;
  o.source = source;
  o.pace = pace;
  return o;
}

struct Delivery {
  Frame frame;
  int64_t at_us;  // steady clock, when next() returned it
};

// Reads `n` frames, failing the test on anything but a frame.
std::vector<Delivery> read_frames(Camera& cam, int n) {
  std::vector<Delivery> out;
  while (static_cast<int>(out.size()) < n) {
    CameraResult r = cam.next(1s);
    const int64_t at = steady_now_us();
    INFO("frame " << out.size() << ": " << to_string(r.status) << " " << r.message);
    REQUIRE(r.status == Status::Frame);
    out.push_back({std::move(r.frame), at});
  }
  return out;
}

struct Pacing {
  double rate_error_pct = 0;  // |delivered frame interval - 1/fps| / (1/fps), robust fit
  double worst_late_ms = 0;   // max (delivery - (origin + pts))
  double median_late_ms = 0;  // median of the same
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

Pacing measure(const std::vector<Delivery>& d, int64_t origin_us, double fps) {
  const double nominal_us = 1e6 / fps;
  Pacing p;
  std::vector<double> late_ms, slopes;
  for (size_t i = 0; i < d.size(); ++i) {
    CHECK(d[i].frame.index == static_cast<int64_t>(i));
    CHECK(d[i].frame.pts_us == std::llround(static_cast<double>(i) * nominal_us));
    const int64_t late_us = d[i].at_us - (origin_us + d[i].frame.pts_us);
    CHECK(late_us >= 0);  // never early: that is the code's part, load can't break it
    late_ms.push_back(double(late_us) / 1e3);
    for (size_t j = 0; j < i; ++j) slopes.push_back(double(d[i].at_us - d[j].at_us) / double(i - j));
  }
  // Theil-Sen: the median of all pairwise slopes, the delivered interval
  // regardless of up to ~29 % of frames delayed by the scheduler.
  p.rate_error_pct = 100.0 * std::abs(median(slopes) - nominal_us) / nominal_us;
  p.worst_late_ms = *std::max_element(late_ms.begin(), late_ms.end());
  p.median_late_ms = median(late_ms);
  return p;
}

// Starts `cam`, reads n frames and checks they keep the 1/fps schedule.
// The fake's schedule is absolute (origin + i/fps): no frame is ever early
// and lateness never accumulates, so every frame of every attempt must be
// never early, with exact pts. What load can break is single wake-ups: on a
// saturated machine (ctest -j, or builds beside the tests, load ~10 on 2
// cores) a sleep ends a scheduler slice or more late, so one interval is long
// and the next short — the machine, not the camera; per-interval limits then
// fail whatever the camera does. So the rate is fitted robustly (Theil-Sen,
// within 2 % of 1/fps), and the best of up to 5 attempts must have its
// median frame less than a quarter of an interval behind its schedule. A
// camera that ignored the rate, drifted (paced from the last delivery), ran
// fast or started late fails these.
// Returns the last attempt's frames.
std::vector<Delivery> check_paced(Camera& cam, int n, const char* what) {
  std::vector<Delivery> d;
  Pacing best{1e9, 1e9, 1e9};
  for (int attempt = 1; attempt <= 5; ++attempt) {
    cam.start();
    const double fps = cam.format().fps;
    d = read_frames(cam, n);
    const Pacing p = measure(d, cam.clock_origin_us(), fps);
    cam.stop();
    std::printf("[capture] %s, attempt %d: %d intervals at %.0f fps, fitted interval off by %.2f %%, "
                "|delivery - schedule| median %.2f ms, worst %.2f ms\n",
                what, attempt, n - 1, fps, p.rate_error_pct, p.median_late_ms, p.worst_late_ms);
    if (p.median_late_ms < best.median_late_ms) best = p;
    if (best.rate_error_pct < 2.0 && best.median_late_ms < 0.25 * 1e3 / fps) break;
  }
  CHECK(best.rate_error_pct < 2.0);
  CHECK(best.median_late_ms < 0.25 * 1e3 / cam.format().fps);
  return d;
}

}  // namespace

TEST_CASE("Paced fake camera delivers an image folder at 25 fps within 10 %") {
  TempDir tmp;
  write_image_folder(tmp.path(), 21);
  FakeCamera cam(options_for(tmp.str(), FakeCameraOptions::Pace::Real));
  CHECK(cam.format().width == 0);  // nothing negotiated before start()
  const auto d = check_paced(cam, 21, "paced image folder");
  CHECK(cam.format().width == 64);
  CHECK(cam.format().height == 48);
  CHECK(cam.format().fps == 25);
  for (const auto& x : d) CHECK(pixel(x.frame) == level(x.frame.index));
  // 21 frames at 25 fps take 0.8 s: the last was due at 800 ms.
  CHECK(d.back().frame.pts_us == 800000);
}

TEST_CASE("Paced fake camera honours an fps override") {
  TempDir tmp;
  write_image_folder(tmp.path(), 26);
  auto o = options_for(tmp.str(), FakeCameraOptions::Pace::Real);
  o.fps = 50;
  FakeCamera cam(o);
  const auto d = check_paced(cam, 26, "paced folder, fps=50");
  CHECK(d.back().frame.pts_us == 500000);  // 25 intervals of 20 ms, not the folder's default 40
  CHECK(cam.format().fps == 50);
}

TEST_CASE("Fast fake camera is much faster than real time, with nominal pts") {
  TempDir tmp;
  write_image_folder(tmp.path(), 100);
  FakeCamera cam(options_for(tmp.str(), FakeCameraOptions::Pace::Fast));
  cam.start();
  const auto t0 = std::chrono::steady_clock::now();
  const auto d = read_frames(cam, 100);
  const double ms = ms_since(t0);
  std::printf("[capture] fast mode: 100 frames (4000 ms of video at 25 fps) in %.1f ms, %.0fx real time\n", ms,
              4000 / ms);
  CHECK(ms < 400);  // at least 10x real time
  CHECK(d.back().frame.pts_us == 99 * 40000);
  CHECK(cam.next(1s).status == Status::EndOfStream);
}

TEST_CASE("Looping delivers more frames than the source has, pts and index monotonic") {
  TempDir tmp;
  write_image_folder(tmp.path(), 5);
  auto o = options_for(tmp.str(), FakeCameraOptions::Pace::Fast);
  o.loop = true;
  FakeCamera cam(o);
  cam.start();
  const auto d = read_frames(cam, 23);
  for (size_t i = 0; i < d.size(); ++i) {
    CHECK(d[i].frame.index == static_cast<int64_t>(i));
    CHECK(pixel(d[i].frame) == level(i % 5));  // the source wrapped around
    if (i > 0) CHECK(d[i].frame.pts_us > d[i - 1].frame.pts_us);
  }
  CHECK(d.back().frame.pts_us == 22 * 40000);
}

TEST_CASE("Without loop the stream ends, and stays ended") {
  TempDir tmp;
  write_image_folder(tmp.path(), 3);
  FakeCamera cam(options_for(tmp.str(), FakeCameraOptions::Pace::Fast));
  cam.start();
  read_frames(cam, 3);
  CHECK(cam.next(10ms).status == Status::EndOfStream);
  CHECK(cam.next(10ms).status == Status::EndOfStream);
  // stop() is idempotent; start() again begins a new stream from 0.
  cam.stop();
  cam.stop();
  cam.start();
  const auto d = read_frames(cam, 1);
  CHECK(d[0].frame.index == 0);
  CHECK(d[0].frame.pts_us == 0);
}

TEST_CASE("Timeout shorter than a frame interval returns Timeout, then the frame") {
  TempDir tmp;
  write_image_folder(tmp.path(), 3);
  auto o = options_for(tmp.str(), FakeCameraOptions::Pace::Real);
  o.fps = 5;  // 200 ms a frame
  FakeCamera cam(o);
  cam.start();
  REQUIRE(cam.next(1s).status == Status::Frame);
  const auto t0 = std::chrono::steady_clock::now();
  CHECK(cam.next(50ms).status == Status::Timeout);
  CHECK(ms_since(t0) == Approx(50).margin(15));
  const CameraResult r = cam.next(1s);
  REQUIRE(r.status == Status::Frame);
  CHECK(r.frame.index == 1);
}

TEST_CASE("next() on a camera not started is an Error status, not a crash") {
  TempDir tmp;
  write_image_folder(tmp.path(), 2);
  FakeCamera cam(options_for(tmp.str(), FakeCameraOptions::Pace::Fast));
  const CameraResult r = cam.next(10ms);
  CHECK(r.status == Status::Error);
  CHECK(r.message == "fake:" + tmp.str() + ": not started");
  cam.start();
  cam.stop();
  CHECK(cam.next(10ms).status == Status::Error);
}

TEST_CASE("Missing source and empty folder give one-line Errors at start()") {
  TempDir tmp;
  FakeCamera missing(options_for((tmp.path() / "nope.mp4").string(), FakeCameraOptions::Pace::Real));
  CHECK_THROWS_MATCHES(missing.start(), Error,
                       Catch::Message("fake:" + (tmp.path() / "nope.mp4").string() + ": no such file or folder"));
  FakeCamera empty(options_for(tmp.str(), FakeCameraOptions::Pace::Real));
  CHECK_THROWS_MATCHES(empty.start(), Error,
                       Catch::Message("fake:" + tmp.str() + ": no .png/.jpg/.jpeg images in folder"));
  std::FILE* f = std::fopen((tmp.path() / "broken.png").c_str(), "w");
  std::fputs("not a png", f);
  std::fclose(f);
  FakeCamera broken(options_for(tmp.str(), FakeCameraOptions::Pace::Real));
  CHECK_THROWS_MATCHES(broken.start(), Error,
                       Catch::Message("fake:" + tmp.str() + ": broken.png: cannot be decoded as an image"));
}

TEST_CASE("An image of another size mid-folder is an Error status naming the frame") {
  TempDir tmp;
  write_image_folder(tmp.path(), 3);
  cv::imwrite((tmp.path() / "frame_003.png").string(), make_image(3, {32, 32}));
  FakeCamera cam(options_for(tmp.str(), FakeCameraOptions::Pace::Fast));
  cam.start();
  read_frames(cam, 3);
  const CameraResult r = cam.next(1s);
  CHECK(r.status == Status::Error);
  CHECK(r.message == "fake:" + tmp.str() + ": frame 3 is 32x32, the stream is 64x48 BGR");
}

TEST_CASE("Paced fake camera plays an MJPG .avi at its own 25 fps within 10 %") {
  TempDir tmp;
  const std::string path = (tmp.path() / "clip.avi").string();
  {
    cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25, {64, 48});
    REQUIRE(w.isOpened());
    for (int k = 0; k < 21; ++k) w.write(make_image(k));
  }
  FakeCamera cam(options_for(path, FakeCameraOptions::Pace::Real));
  const auto d = check_paced(cam, 21, "paced MJPG avi");
  CHECK(cam.format().width == 64);
  CHECK(cam.format().fps == Approx(25));
  for (const auto& x : d) CHECK(std::abs(pixel(x.frame) - level(x.frame.index)) <= 4);  // JPEG is lossy
  cam.start();
  CameraResult r;
  for (int k = 0; k <= 21; ++k) r = cam.next(1s);
  CHECK(r.status == Status::EndOfStream);
}

TEST_CASE("A file that is not a video is a one-line start() Error naming the fake") {
  TempDir tmp;
  const std::string path = (tmp.path() / "clip.mp4").string();
  std::FILE* f = std::fopen(path.c_str(), "w");
  std::fputs("this is not a video", f);
  std::fclose(f);
  FakeCamera cam(options_for(path, FakeCameraOptions::Pace::Real));
  try {
    cam.start();
    FAIL("start() accepted a text file");
  } catch (const Error& e) {
    const std::string m = e.what();
    std::printf("[capture] not a video: \"%s\"\n", m.c_str());
    CHECK(m.rfind("fake:" + path + ": ", 0) == 0);
    CHECK(m.find(path, 5 + path.size()) == std::string::npos);  // the path is said once
    CHECK(m.find('\n') == std::string::npos);
  }
}

TEST_CASE("Looping a video reopens it and keeps counting") {
  TempDir tmp;
  const std::string path = (tmp.path() / "clip.avi").string();
  {
    cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25, {64, 48});
    for (int k = 0; k < 4; ++k) w.write(make_image(k));
  }
  auto o = options_for(path, FakeCameraOptions::Pace::Fast);
  o.loop = true;
  FakeCamera cam(o);
  cam.start();
  const auto d = read_frames(cam, 10);
  CHECK(d.back().frame.index == 9);
  CHECK(d.back().frame.pts_us == 9 * 40000);
  CHECK(std::abs(pixel(d[9].frame) - level(1)) <= 4);
}
