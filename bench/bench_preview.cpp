// bench_preview: the kiosk's live composite preview on real
// footage while tracking runs. A /work/shared/media clip, scaled and cropped
// to 640x480, is the fake camera (real-time pace, looped); another clip,
// likewise 640x480, is the prepared target. faceboothd's daemon (its kiosk,
// on a loopback port) runs; a client holds /kiosk/composite.mjpg open the
// whole time, as the page's toggle does, and /kiosk/state is polled every
// 100 ms. Two phases:
//   idle       — the kiosk's thread tracks the camera and feeds the composite;
//   recording  — a take (Daemon::take_now(), the button's path): the
//                recorder's tracker feeds it.
// Per phase, JSON lines: composite_fps (composited frames a second; the
// target is >= 15), tracking_fps and camera_fps (the live tracker's states
// and the camera's frames a second over the same window: tracking keeps the
// camera's rate when they match), stream_fps (JPEG parts the client got), and
// where the composite's time goes (mean ms per composited frame: align,
// colour, blend, parse, jpeg). Each line carries the 1-minute load average
// and whether the face parse was on.
//   bench_preview [--source CLIP] [--target CLIP] [--idle-s S] [--take-s S] [--no-composite 1] [--parse 0|1]
// --no-composite 1: nobody opens the composite stream (the baseline: tracking
// and the camera preview alone); composite_fps is then 0.
// --parse 0: replay.parse = "off" (the composite without the face parse); default 1.
// The clips made from the shared media live in a temporary folder, removed at the end.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/daemon.h"
#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/model/model.h"
#include "pipeline/replay/replay.h"
// After the headers above (Eigen): included before them, Eigen's product headers fail to compile.
#include <httplib.h>

using namespace facebooth;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

double load1() {
  double l[3];
  return getloadavg(l, 3) > 0 ? l[0] : -1;
}

// The clip scaled to cover 640x480 and cropped about its centre, at its own rate.
void write_640x480(const std::string& in, const std::string& out) {
  VideoReader r(in);
  const double fps = r.info().fps > 0 ? r.info().fps : 30;
  VideoWriterOptions o;
  o.fps = fps;
  VideoWriter w(out, 640, 480, o);
  Frame f;
  int n = 0;
  while (r.read(f)) {
    const double s = std::max(640.0 / f.image.cols, 480.0 / f.image.rows);
    cv::Mat big;
    cv::resize(f.image, big, cv::Size(), s, s, s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
    const cv::Rect crop((big.cols - 640) / 2, (big.rows - 480) / 2, 640, 480);
    w.write(big(crop).clone());
    ++n;
  }
  w.finish();
  if (n == 0) throw Error(in, "no frames");
}

int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t n = sizeof a;
  int port = 0;
  if (fd >= 0 && ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n) == 0)
    port = ntohs(a.sin_port);
  if (fd >= 0) ::close(fd);
  if (port == 0) throw Error("bench_preview: no free loopback port");
  return port;
}

struct Sample {
  double t = 0;
  std::string state;
  int64_t composited = 0, composite_frames = 0, tracked = 0, recorded = 0, preview_frames = 0;
  nlohmann::json ms;
};

}  // namespace

int main(int argc, char** argv) {
  std::string shared = FACEBOOTH_BENCH_SHARED;
  std::string source = shared + "/media/clip_lp_d10_woman_selfie_talking.mp4";
  std::string target = shared + "/media/clip_vr_4_woman_bluebg_talking.mp4";
  double idle_s = 6, take_s = 8;
  bool composite = true, parse = true;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--source")) source = argv[i + 1];
    if (!std::strcmp(argv[i], "--target")) target = argv[i + 1];
    if (!std::strcmp(argv[i], "--idle-s")) idle_s = std::atof(argv[i + 1]);
    if (!std::strcmp(argv[i], "--take-s")) take_s = std::atof(argv[i + 1]);
    if (!std::strcmp(argv[i], "--no-composite")) composite = std::atoi(argv[i + 1]) == 0;
    if (!std::strcmp(argv[i], "--parse")) parse = std::atoi(argv[i + 1]) != 0;
  }
  const fs::path dir = fs::temp_directory_path() / ("facebooth-bench-preview-" + std::to_string(getpid()));
  int rc = 0;
  try {
    for (const auto& c : {source, target})
      if (!fs::exists(c)) throw Error(c, "no such clip (bench_preview needs the shared media)");
    fs::create_directories(dir / "clips");
    std::fprintf(stderr, "bench_preview: making 640x480 clips in %s\n", dir.c_str());
    write_640x480(source, (dir / "clips" / "camera.mp4").string());
    write_640x480(target, (dir / "clips" / "target.mp4").string());
    {
      std::fprintf(stderr, "bench_preview: preparing the target (tracking it)\n");
      const FaceModel model = FaceModel::load(FaceModel::default_path());
      const LandmarkDetector detector;
      prepare_target((dir / "clips" / "target.mp4").string(), (dir / "prepared").string(), model, detector);
    }
    std::FILE* presses = std::fopen((dir / "presses.txt").c_str(), "w");
    if (presses) std::fclose(presses);
    const int port = free_port();
    char take_len[32];
    std::snprintf(take_len, sizeof take_len, "%.2f", take_s);
    daemon::Config cfg = daemon::parse_config(
        "[camera]\nspec = \"file:" + (dir / "clips" / "camera.mp4").string() + "?pace=real&loop=1\"\n[trigger]\nspec = \"script:" +
            (dir / "presses.txt").string() + "\"\n[targets]\nfolders = [\"" + (dir / "prepared").string() +
            "\"]\n[take]\nlength_s = " + take_len + "\n[paths]\noutput = \"" + (dir / "output").string() +
            "\"\nstate = \"" + (dir / "state").string() + "\"\n[replay]\naudio = \"none\"\nparse = \"" + std::string(parse ? "on" : "off") + "\"\n[status]\nlisten = \"127.0.0.1:" +
            std::to_string(port) + "\"\n",
        "bench.toml");
    daemon::Daemon d(cfg);

    // The page's composite stream, held open.
    std::atomic<bool> done{false};
    std::atomic<int64_t> parts{0};
    std::thread viewer([&] {
      while (!done && composite) {
        httplib::Client c("127.0.0.1", port);
        c.set_read_timeout(5, 0);
        std::string tail;
        c.Get("/kiosk/composite.mjpg", [&](const char* data, size_t n) {
          tail.append(data, n);
          for (size_t at; (at = tail.find("--fbframe")) != std::string::npos;) {
            ++parts;
            tail.erase(0, at + 9);
          }
          if (tail.size() > 16) tail.erase(0, tail.size() - 16);
          return !done.load();
        });
        if (!done) std::this_thread::sleep_for(std::chrono::milliseconds(200));
      }
    });
    std::vector<Sample> samples;
    std::vector<int64_t> parts_at;
    std::mutex smu;
    const Clock::time_point t0 = Clock::now();
    std::thread poller([&] {
      httplib::Client c("127.0.0.1", port);
      while (!done) {
        if (auto r = c.Get("/kiosk/state"); r && r->status == 200) {
          try {
            const auto j = nlohmann::json::parse(r->body);
            Sample s;
            s.t = std::chrono::duration<double>(Clock::now() - t0).count();
            s.state = j["status"]["state"].get<std::string>();
            const auto& p = j["preview"];
            s.composited = p["composite"]["composited"].get<int64_t>();
            s.composite_frames = p["composite"]["frames"].get<int64_t>();
            s.tracked = p["tracked_frames"].get<int64_t>();
            s.recorded = p["recorded_frames"].get<int64_t>();
            s.preview_frames = p["frames"].get<int64_t>();
            s.ms = p["composite"]["ms"];
            std::lock_guard lock(smu);
            samples.push_back(s);
            parts_at.push_back(parts.load());
          } catch (const std::exception&) {
          }
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    });
    const auto print = [&](const char* phase, const char* metric, double value, const char* unit,
                           nlohmann::json extra = nlohmann::json::object()) {
      nlohmann::json j = {{"bench", "preview"}, {"phase", phase}, {"metric", metric}, {"value", value},
                          {"unit", unit},      {"width", 640},    {"height", 480},    {"load_avg_1m", load1()},
                          {"composite_watched", composite}, {"parse", parse}};
      j.update(extra);
      std::printf("%s\n", j.dump().c_str());
      std::fflush(stdout);
    };
    // Idle: wait for the first composite (the target loaded, the tracker warm), then measure.
    std::fprintf(stderr, "bench_preview: idle, waiting for the composite\n");
    const Clock::time_point wait_end = Clock::now() + std::chrono::seconds(60);
    while (Clock::now() < wait_end) {
      {
        std::lock_guard lock(smu);
        if (!samples.empty() && (samples.back().composited > 5 || (!composite && samples.back().preview_frames > 5)))
          break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    size_t idle_from;
    {
      std::lock_guard lock(smu);
      idle_from = samples.size() - 1;
    }
    std::fprintf(stderr, "bench_preview: idle for %.0f s\n", idle_s);
    std::this_thread::sleep_for(std::chrono::duration<double>(idle_s));
    size_t idle_to;
    {
      std::lock_guard lock(smu);
      idle_to = samples.size() - 1;
    }
    std::fprintf(stderr, "bench_preview: a %.1f s take\n", take_s);
    const daemon::Job job = d.take_now();
    done = true;
    poller.join();
    viewer.join();
    if (job.state != daemon::Job::State::Done) std::fprintf(stderr, "bench_preview: note: take %s\n", job.error.c_str());

    const auto report = [&](const char* phase, const Sample& a, const Sample& b, int64_t pa, int64_t pb, bool take) {
      const double dt = b.t - a.t;
      if (dt <= 0) return;
      const nlohmann::json ctx = {{"window_s", dt}};
      print(phase, "composite_fps", static_cast<double>(b.composited - a.composited) / dt, "fps", ctx);
      print(phase, "stream_fps", static_cast<double>(pb - pa) / dt, "fps", ctx);
      if (take) {
        print(phase, "tracking_fps", static_cast<double>(b.tracked - a.tracked) / dt, "fps", ctx);
        print(phase, "camera_fps", static_cast<double>(b.recorded - a.recorded) / dt, "fps",
              {{"window_s", dt}, {"tracker_behind_frames_at_end", b.recorded - b.tracked}});
      } else {  // idle: one preview frame per tracked camera frame
        print(phase, "tracking_fps", static_cast<double>(b.preview_frames - a.preview_frames) / dt, "fps", ctx);
      }
      // Means so far (cumulative) at the window's end.
      for (const char* stage : {"align", "colour", "blend", "parse", "jpeg"})
        print(phase, (std::string("ms_") + stage).c_str(), b.ms.value(stage, 0.0), "ms");
    };
    report("idle", samples[idle_from], samples[idle_to], parts_at[idle_from], parts_at[idle_to], false);
    // Recording: from the first sample with frames recorded to the last while recording.
    size_t r0 = samples.size(), r1 = samples.size();
    for (size_t i = idle_to; i < samples.size(); ++i) {
      if (samples[i].state == "recording" && samples[i].recorded > 0) {
        if (r0 == samples.size()) r0 = i;
        r1 = i;
      }
    }
    if (r0 < samples.size() && r1 > r0) {
      report("recording", samples[r0], samples[r1], parts_at[r0], parts_at[r1], true);
    } else {
      std::fprintf(stderr, "bench_preview: no recording window seen\n");
      rc = 1;
    }
    print("take", "tracked_live_fraction",
          job.frames > 0 ? static_cast<double>(job.tracked_live) / static_cast<double>(job.frames) : 0, "",
          {{"frames", job.frames}, {"tracked_live", job.tracked_live}});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_preview: %s\n", e.what());
    rc = 1;
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  return rc;
}
