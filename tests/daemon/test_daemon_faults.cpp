// faceboothd faults, in process: the tracker queue's
// catch-up path, a take with no face, camera stalls, trigger bounce, a stuck
// button, and a full disk while the take or the result is written. The
// recorder (record_take) and the Daemon class run here with fakes from
// capture/, so these also run under TSan (scripts/sanitize).
#include <catch2/catch.hpp>

#include <sys/mount.h>
#include <unistd.h>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "capture/clock.h"
#include "capture/fake_camera.h"
#include "capture/fake_gpio_line.h"
#include "capture/fake_trigger.h"
#include "capture/gpio_trigger.h"
#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/daemon.h"
#include "firmware-app/daemon/job.h"
#include "firmware-app/daemon/recorder.h"
#include "pipeline/media/media.h"
#include "pipeline/model/model.h"
#include "tests/daemon/booth.h"
#include "tests/daemon/daemon_test_util.h"

using namespace facebooth;
using namespace facebooth::test;
using namespace std::chrono_literals;
namespace fs = std::filesystem;
using nlohmann::json;
using daemon::Job;

namespace {

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}
const LandmarkDetector& detector() {
  static const LandmarkDetector d(FACEBOOTH_DLIB_LANDMARKS);
  return d;
}

FakeCamera fake_camera(const std::string& spec) { return FakeCamera(parse_fake_camera_spec(spec)); }
FakeTrigger script_trigger(const std::string& text, std::optional<int64_t> origin = std::nullopt) {
  return FakeTrigger(parse_trigger_script(text, "presses"), origin);
}

// A take of `length_s` into <dir>/take.mp4 (dir made if needed), started now.
daemon::TakeRequest take_request(const std::string& dir, double length_s, int queue_frames = 90) {
  fs::create_directories(dir);
  daemon::TakeRequest rq;
  rq.take_path = dir + "/take.mp4";
  rq.length_s = length_s;
  rq.queue_frames = queue_frames;
  rq.started_by_us = steady_now_us();
  return rq;
}

// Files in `dir` whose name starts with '.' (AtomicFile/VideoWriter temporaries).
int temporaries_in(const std::string& dir) {
  int n = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) n += e.path().filename().string()[0] == '.';
  return n;
}
int files_in(const std::string& dir) {
  int n = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) n += e.is_regular_file() ? 1 : 0;
  return n;
}

// A booth in `dir` over the generated fixture's prepared target; `camera` is
// a fake camera spec; extra TOML appended.
daemon::Config booth(const std::string& dir, const std::string& camera, const std::string& extra = "") {
  const Booth b = booth_in(dir, camera, fixture_clips(320, 320, 90).prepared, "", "[replay]\naudio = \"none\"\n" + extra);
  return daemon::load_config(b.config);
}

json status_of(const std::string& state_dir) { return json::parse(read_text(state_dir + "/status.json")); }

// A tmpfs of `bytes` mounted on `dir` for the life of the object: a disk that
// fills up. Needs root (CAP_SYS_ADMIN); mounted() says whether it is, why() why not.
class SmallDisk {
 public:
  SmallDisk(const std::string& dir, size_t bytes) : dir_(dir) {
    fs::create_directories(dir);
    if (::geteuid() != 0) {
      why_ = "not root: cannot mount a small tmpfs";
      return;
    }
    const std::string opts = "size=" + std::to_string(bytes) + ",mode=0755";
    if (::mount("tmpfs", dir.c_str(), "tmpfs", MS_NOSUID | MS_NODEV, opts.c_str()) != 0) {
      why_ = std::string("mount tmpfs on ") + dir + ": " + std::strerror(errno);
      return;
    }
    mounted_ = true;
  }
  ~SmallDisk() {
    if (mounted_) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  SmallDisk(const SmallDisk&) = delete;
  SmallDisk& operator=(const SmallDisk&) = delete;
  bool mounted() const { return mounted_; }
  const std::string& why() const { return why_; }
  // Space freed (the operator cleaned up): the same mount, a new size.
  void resize(size_t bytes) {
    const std::string opts = "size=" + std::to_string(bytes);
    REQUIRE(::mount("tmpfs", dir_.c_str(), "tmpfs", MS_REMOUNT | MS_NOSUID | MS_NODEV, opts.c_str()) == 0);
  }

 private:
  std::string dir_;
  std::string why_;
  bool mounted_ = false;
};

// Root must be able to mount (CI runs the suite as root: the disk-full tests
// must run there); anyone else skips them, saying so.
bool need_small_disk(const SmallDisk& disk) {
  if (disk.mounted()) return true;
  if (::geteuid() == 0) FAIL("running as root but " << disk.why());
  WARN("disk-full test skipped: " << disk.why());
  return false;
}

// A button the test presses by hand (from on_frame, say), or whose events it
// queues with any time stamp.
class ManualTrigger final : public Trigger {
 public:
  void push(TriggerEvent::Kind kind, int64_t time_us) {
    std::lock_guard lock(mu_);
    events_.push_back({kind, time_us});
    cv_.notify_all();
  }
  void press() { push(TriggerEvent::Kind::Press, steady_now_us()); }
  std::optional<TriggerEvent> wait(std::chrono::microseconds timeout) override {
    std::unique_lock lock(mu_);
    cv_.wait_for(lock, timeout, [&] { return stopped_ || !events_.empty(); });
    if (events_.empty()) return std::nullopt;
    const TriggerEvent e = events_.front();
    events_.erase(events_.begin());
    return e;
  }
  void stop() override {
    std::lock_guard lock(mu_);
    stopped_ = true;
    cv_.notify_all();
  }
  std::string description() const override { return "manual"; }
  size_t pending() {
    std::lock_guard lock(mu_);
    return events_.size();
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<TriggerEvent> events_;
  bool stopped_ = false;
};

double mean_landmark_distance(const FaceState& a, const FaceState& b) {
  double sum = 0;
  for (int i = 0; i < kNumLandmarks; ++i) sum += cv::norm(a.landmarks.pt[i] - b.landmarks.pt[i]);
  return sum / kNumLandmarks;
}

}  // namespace

TEST_CASE("recorder: a full tracker queue catches up from the take file, every frame tracked once, in order",
          "[daemon][faults][recorder]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const std::string dir = fresh_dir("overflow");
  FakeTrigger idle = script_trigger("");
  // Reference: a queue long enough for the whole take, every frame tracked live.
  FakeCamera cam_live = fake_camera("file:" + clips.source + "?pace=fast");
  const daemon::TakeResult live =
      daemon::record_take(cam_live, idle, model(), detector(), take_request(dir + "/live", 3.0, 1000));
  INFO(live.error);
  REQUIRE(live.error.empty());
  REQUIRE(live.frames == clips.frames);
  CHECK(live.tracked_live == clips.frames);
  REQUIRE(live.track.frames.size() == static_cast<size_t>(clips.frames));
  REQUIRE(live.track.pts_us.size() == static_cast<size_t>(clips.frames));

  // A queue of 2 behind a camera delivering as fast as it decodes: the tracker
  // (detection + fit, several ms a frame) falls behind within a few frames.
  FakeCamera cam = fake_camera("file:" + clips.source + "?pace=fast");
  const daemon::TakeResult r =
      daemon::record_take(cam, idle, model(), detector(), take_request(dir + "/behind", 3.0, 2));
  INFO(r.error);
  REQUIRE(r.error.empty());
  REQUIRE(r.frames == clips.frames);
  CHECK(probe(r.take).frame_count == clips.frames);
  CHECK(r.tracked_live >= 2);  // the queue's frames at least
  CHECK(r.tracked_live < r.frames);  // the rest came from the file
  std::printf("[daemon] overflow: %lld of %lld frames tracked live, the rest caught up from the take file\n",
              static_cast<long long>(r.tracked_live), static_cast<long long>(r.frames));
  REQUIRE(r.track.frames.size() == static_cast<size_t>(r.frames));
  REQUIRE(r.track.pts_us.size() == static_cast<size_t>(r.frames));
  for (size_t i = 0; i < r.track.pts_us.size(); ++i) {
    INFO("frame " << i);
    CHECK(r.track.pts_us[i] == live.track.pts_us[i]);  // once each, in order, on the take's clock
  }
  // The same faces as the all-live track: the caught-up frames are the take
  // file's (H.264) pixels, not the camera's, so within a pixel or so.
  int both = 0;
  double worst = 0, sum = 0;
  for (size_t i = 0; i < r.track.frames.size(); ++i) {
    if (!r.track.frames[i].tracked || !live.track.frames[i].tracked) continue;
    const double d = mean_landmark_distance(r.track.frames[i], live.track.frames[i]);
    worst = std::max(worst, d);
    sum += d;
    ++both;
  }
  std::printf("[daemon] overflow vs all-live: %d frames tracked in both (of %zu, %zu live), mean landmark distance "
              "%.3f px, worst frame %.3f px\n",
              both, r.track.tracked_count(), live.track.tracked_count(), both ? sum / both : 0.0, worst);
  CHECK(static_cast<int64_t>(r.track.tracked_count()) >= static_cast<int64_t>(live.track.tracked_count()) - 2);
  CHECK(both >= clips.frames - 4);
  CHECK(sum / std::max(1, both) < 1.0);
  CHECK(worst < 3.0);
}

TEST_CASE("recorder: a camera stall shorter than the timeout is survived, a longer one fails keeping the take",
          "[daemon][faults][recorder]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const std::string dir = fresh_dir("stall");
  FakeTrigger idle = script_trigger("");
  {
    FakeCamera cam = fake_camera("file:" + clips.source + "?pace=fast&stall=10:0.4");
    daemon::TakeRequest rq = take_request(dir + "/short", 1.0);
    rq.camera_timeout_s = 1.5;
    const daemon::TakeResult r = daemon::record_take(cam, idle, model(), detector(), rq);
    INFO(r.error);
    CHECK(r.error.empty());
    CHECK(r.frames == 30);
    CHECK(r.filled == 0);  // a stall loses no sequence number: nothing to fill
    CHECK(r.track.frames.size() == 30);
    CHECK(probe(r.take).frame_count == 30);
  }
  {
    FakeCamera cam = fake_camera("file:" + clips.source + "?pace=fast&stall=10:5");
    daemon::TakeRequest rq = take_request(dir + "/long", 1.0);
    rq.camera_timeout_s = 0.5;
    const daemon::TakeResult r = daemon::record_take(cam, idle, model(), detector(), rq);
    CHECK(r.error == "camera failed: fake:" + clips.source + ": no frame for 0.50 s");
    CHECK(r.frames == 10);
    REQUIRE(r.take == rq.take_path);  // the failed take is kept
    CHECK(probe(r.take).frame_count == 10);
    CHECK(temporaries_in(dir + "/long") == 0);
  }
}

TEST_CASE("recorder: a disconnect mid-take keeps what was recorded, and the camera works at the next take",
          "[daemon][faults][recorder]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const std::string dir = fresh_dir("disconnect");
  FakeTrigger idle = script_trigger("");
  FakeCamera cam = fake_camera("file:" + clips.source + "?pace=fast&disconnect=12");
  const daemon::TakeResult r = daemon::record_take(cam, idle, model(), detector(), take_request(dir, 1.0));
  CHECK(r.error.find("camera failed: fake:") == 0);
  CHECK(r.error.find("disconnected after 12 frames") != std::string::npos);
  CHECK(r.frames == 12);
  REQUIRE_FALSE(r.take.empty());
  CHECK(probe(r.take).frame_count == 12);
  // Replugged (start() again): the next take records until the fault's frame again.
  const daemon::TakeResult again =
      daemon::record_take(cam, idle, model(), detector(), take_request(dir + "/next", 0.2));
  INFO(again.error);
  CHECK(again.error.empty());
  CHECK(again.frames == 6);
}

TEST_CASE("recorder: a bouncing press or one queued before the take does not stop it, a press during it does",
          "[daemon][faults][trigger]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const std::string dir = fresh_dir("bounce");
  {
    // The press that started the take, bouncing for 150 ms (a trigger without debounce).
    const int64_t t0 = steady_now_us();
    FakeTrigger bouncy = script_trigger("0 press\n0.02 release\n0.04 press\n0.1 release\n0.15 press\n", t0);
    FakeCamera cam = fake_camera("file:" + clips.source + "?pace=real");
    daemon::TakeRequest rq = take_request(dir + "/bouncing", 1.0);
    rq.started_by_us = t0;
    const daemon::TakeResult r = daemon::record_take(cam, bouncy, model(), detector(), rq);
    INFO(r.error);
    CHECK(r.error.empty());
    CHECK(r.frames == 30);  // the whole take
    CHECK(bouncy.finished());  // the bounces were read, and ignored
  }
  {
    // Pressed twice while the daemon was starting (1 s and 0.5 s ago): the
    // first press starts the take, the second was no reaction to it.
    const int64_t t0 = steady_now_us();
    ManualTrigger button;
    button.push(TriggerEvent::Kind::Press, t0 - 500'000);
    FakeCamera cam = fake_camera("file:" + clips.source + "?pace=real");
    daemon::TakeRequest rq = take_request(dir + "/queued", 1.0);
    rq.started_by_us = t0 - 1'000'000;
    const daemon::TakeResult r = daemon::record_take(cam, button, model(), detector(), rq);
    INFO(r.error);
    CHECK(r.error.empty());
    CHECK(r.frames == 30);
    CHECK(button.pending() == 0);  // read, and dropped
  }
  {
    // A press after the 10th frame (0.33 s of recording) stops the take there.
    const int64_t t0 = steady_now_us();
    ManualTrigger button;
    FakeCamera cam = fake_camera("file:" + clips.source + "?pace=real");
    daemon::TakeRequest rq = take_request(dir + "/stopped", 2.0);
    rq.started_by_us = t0;
    rq.on_frame = [&](int64_t recorded, int64_t) {
      if (recorded == 10) button.press();
    };
    const daemon::TakeResult r = daemon::record_take(cam, button, model(), detector(), rq);
    INFO(r.error);
    CHECK(r.error.empty());
    CHECK(r.frames == 10);
    CHECK(probe(r.take).frame_count == 10);
    CHECK(r.track.frames.size() == 10);
  }
}

TEST_CASE("recorder: a stuck button is one press, and it does not stop the take", "[daemon][faults][trigger]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const std::string dir = fresh_dir("stuck");
  FakeGpioScript s;
  s.offset = 17;
  s.edges = bouncing_edge(50'000, 1, 3, 2'000);  // pressed (bouncing), then held for good
  GpioTriggerOptions o;
  o.offset = 17;
  o.debounce_ms = 30;
  const int64_t origin = steady_now_us();
  GpioTrigger button(o, std::make_unique<FakeGpioLine>(s, origin));
  const auto press = button.wait(2s);
  REQUIRE(press);
  CHECK(press->kind == TriggerEvent::Kind::Press);
  CHECK(press->time_us == origin + 50'000);

  FakeCamera cam = fake_camera("file:" + clips.source + "?pace=real");
  daemon::TakeRequest rq = take_request(dir, 1.0);
  rq.started_by_us = press->time_us;
  const daemon::TakeResult r = daemon::record_take(cam, button, model(), detector(), rq);
  INFO(r.error);
  CHECK(r.error.empty());
  CHECK(r.frames == 30);  // held for the whole take: not a second press
  int events = 0;
  while (button.wait(100ms)) ++events;  // still held: nothing more, ever
  CHECK(events == 0);
  CHECK(button.ignored_edges() == 6);  // the bounce's edges
}

TEST_CASE("faceboothd: a take where no face is ever found fails, keeps the take, and the booth is idle again",
          "[daemon][faults]") {
  const std::string dir = fresh_dir("noface");
  // 40 frames of smooth noise: no face anywhere.
  const std::string clip = dir + "/noface.mp4";
  {
    VideoWriterOptions o;
    o.fps = 30;
    VideoWriter w(clip, 320, 320, o);
    cv::RNG rng(12);
    for (int i = 0; i < 40; ++i) {
      cv::Mat img(320, 320, CV_8UC3);
      rng.fill(img, cv::RNG::UNIFORM, 0, 255);
      cv::GaussianBlur(img, img, cv::Size(0, 0), 6);
      w.write(img);
    }
    w.finish();
  }
  daemon::Daemon d(booth(dir, "file:" + clip + "?pace=fast", "[take]\nlength_s = 1\n[privacy]\nkeep_takes_h = 24\n"));
  const Job job = d.take_now();
  CHECK(job.state == Job::State::Failed);
  CHECK(job.error == job.take + ": no face found in any frame");
  CHECK(job.frames == 30);
  REQUIRE(fs::exists(job.take));  // kept: it can be looked at, or replayed by hand
  CHECK(probe(job.take).frame_count == 30);
  CHECK_FALSE(fs::exists(job.output));
  const daemon::Job saved = daemon::load_job(daemon::job_path(dir + "/state", job.id));
  CHECK(saved.state == Job::State::Failed);
  CHECK(saved.error == job.error);
  const json s = status_of(dir + "/state");
  CHECK(s["state"] == "idle");
  CHECK(s["takes_failed"] == 1);
  CHECK(s["last_error"] == job.id + ": " + job.error);

  // With the kiosk's default keep_takes_h = 0 the failed take goes at once.
  const std::string dir0 = fresh_dir("noface-keep0");
  daemon::Daemon d0(booth(dir0, "file:" + clip + "?pace=fast", "[take]\nlength_s = 1\n"));
  const Job job0 = d0.take_now();
  CHECK(job0.state == Job::State::Failed);
  CHECK(job0.take.empty());
  CHECK_FALSE(fs::exists(dir0 + "/state/takes/" + job0.id + ".mp4"));
  CHECK(daemon::load_job(daemon::job_path(dir0 + "/state", job0.id)).deleted_why == "retention");
}

// On the 17:48 tree this found the queued-presses defect (the take stopped
// at 0 frames; fixed in the recorder). A crash in the quality report seen
// once was objects built against two versions of blend.h; a clean build passes.
TEST_CASE("faceboothd: a bouncing press starts one take, which records in full", "[daemon][faults][trigger]") {
  const std::string dir = fresh_dir("bounce-run");
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  daemon::Config cfg = booth(dir, "file:" + clips.source + "?pace=fast", "[take]\nlength_s = 1\n");
  // A bouncing press at 0.2 s (a trigger without debounce: the script).
  write_text(dir + "/presses.txt",
             "0.2 press\n0.205 release\n0.21 press\n0.22 release\n0.23 press\n0.25 release\n0.26 press\n");
  daemon::Daemon d(cfg);
  std::atomic<bool> stop{false};
  int rc = -1;
  std::thread runner([&] { rc = d.run(stop); });
  const json s = wait_status(dir + "/state", [](const json& j) {
    return (j["takes_done"].get<int>() + j["takes_failed"].get<int>()) >= 1 && j["state"] == "idle";
  }, 180);
  std::this_thread::sleep_for(1s);  // a second take would have started by now
  stop = true;
  d.wake();
  runner.join();
  CHECK(rc == 0);
  INFO(s.dump());
  CHECK(s["takes_done"] == 1);
  const auto jobs = daemon::load_jobs(dir + "/state");
  REQUIRE(jobs.size() == 1);
  CHECK(jobs[0].state == Job::State::Done);
  CHECK(jobs[0].frames == 30);
  CHECK(status_of(dir + "/state")["state"] == "stopped");
}

TEST_CASE("faceboothd: the disk fills while the take is written: clear error, nothing left behind, idle, next take works",
          "[daemon][faults][disk]") {
  const std::string dir = fresh_dir("full-take");
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  SmallDisk disk(dir + "/state/takes", 16 * 1024);  // the takes' disk: 16 KiB, a 1 s take is ~100 KiB
  if (!need_small_disk(disk)) return;
  daemon::Daemon d(booth(dir, "file:" + clips.source + "?pace=fast", "[take]\nlength_s = 1\n"));
  const Job job = d.take_now();
  INFO(job.error);
  CHECK(job.state == Job::State::Failed);
  CHECK(job.error.find("recording failed: ") == 0);
  CHECK(job.error.find(dir + "/state/takes/" + job.id + ".mp4") != std::string::npos);  // names the file
  CHECK(job.take.empty());  // incomplete: not kept
  CHECK(files_in(dir + "/state/takes") == 0);  // no half take, no temporary filling the disk
  CHECK(daemon::load_job(daemon::job_path(dir + "/state", job.id)).state == Job::State::Failed);
  const json s = status_of(dir + "/state");
  CHECK(s["state"] == "idle");
  CHECK(s["takes_failed"] == 1);

  disk.resize(64 << 20);  // space freed: the booth carries on
  const Job next = d.take_now();
  INFO(next.error);
  CHECK(next.state == Job::State::Done);
  CHECK(probe(next.output).frame_count == clips.frames);
}

TEST_CASE("faceboothd: the disk fills while the result is written: the take is kept, clear error, idle, next take works",
          "[daemon][faults][disk]") {
  const std::string dir = fresh_dir("full-result");
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  SmallDisk disk(dir + "/output", 16 * 1024);  // the results' disk: a 3 s result is ~300 KiB
  if (!need_small_disk(disk)) return;
  daemon::Daemon d(booth(dir, "file:" + clips.source + "?pace=fast", "[take]\nlength_s = 1\n[privacy]\nkeep_takes_h = 24\n"));
  const Job job = d.take_now();
  INFO(job.error);
  CHECK(job.state == Job::State::Failed);
  CHECK(job.error.find(job.output) != std::string::npos);  // names the result
  REQUIRE(fs::exists(job.take));  // the take was complete: kept
  CHECK(probe(job.take).frame_count == 30);
  CHECK(fs::exists(job.track));
  CHECK(files_in(dir + "/output") == 0);  // no half result, no temporary
  const json s = status_of(dir + "/state");
  CHECK(s["state"] == "idle");
  CHECK(s["takes_failed"] == 1);

  disk.resize(64 << 20);
  const Job next = d.take_now();
  INFO(next.error);
  CHECK(next.state == Job::State::Done);
  CHECK(probe(next.output).frame_count == clips.frames);
}
