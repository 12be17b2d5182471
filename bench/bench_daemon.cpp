// bench_daemon: end of a take -> composited result on disk, the booth's wait.
// A 10 s 640x480 take (fake camera playing a generated fixture in real time,
// tracked on the fly by the daemon's recorder) into a prepared 10 s target,
// through Daemon::take_now() — the same path a button press takes.
// Prints JSON lines with the load average (1 min) before and after the take;
// the goal is <= 1 s with the streaming replay (--stream on: replay.stream =
// "on", composited while the take records; the daemon's default is off until
// it keeps up beside the tracker), <= 3 s with the whole-clip replay after
// the take (--stream off).
//   bench_daemon [--frames N] [--width W] [--height H] [--stream on|off] [--target-width W --target-height H]
// --target-width/--target-height: a target of that size (e.g. 1920x1080; goal
// <= 2 s streaming), the take still W x H (the same generated pair, the take
// its centre cropped to W:H and scaled).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/daemon.h"
#include "bench/bench_fixture.h"
#include "fixtures/fixtures.h"
#include "pipeline/common/paths.h"
#include "pipeline/media/media.h"
#include "pipeline/model/model.h"
#include "pipeline/replay/replay.h"

using namespace facebooth;
namespace fs = std::filesystem;

namespace {
double load_1min() {
  std::ifstream in("/proc/loadavg");
  double l = -1;
  in >> l;
  return l;
}

// bench_fixture.h's pair generated at the target's size; the take is its
// source clip's centre cropped to the take's aspect and scaled to its size.
void write_clips_of_two_sizes(const fs::path& dir, int width, int height, int target_width, int target_height,
                              int frames, LandmarkDetector& detector) {
  fixtures::FixtureSpec spec;
  spec.width = target_width;
  spec.height = target_height;
  spec.frames = frames;
  spec.fps = 30;
  fs::create_directories(dir / "clips");
  const fixtures::Pair pair = fixtures::generate_pair(spec, 0.1 * (frames - 1) / spec.fps, detector);
  VideoWriterOptions o;
  o.fps = spec.fps;
  {
    VideoWriter w((dir / "clips" / "target.mp4").string(), target_width, target_height, o);
    for (const auto& img : pair.target.images) w.write(img);
    w.finish();
  }
  {
    const double aspect = static_cast<double>(width) / height;
    int cw = target_width, ch = target_height;
    if (static_cast<double>(cw) / ch > aspect) cw = static_cast<int>(std::lround(ch * aspect));
    else ch = static_cast<int>(std::lround(cw / aspect));
    const cv::Rect crop((target_width - cw) / 2, (target_height - ch) / 2, cw, ch);
    VideoWriter w((dir / "clips" / "source.mp4").string(), width, height, o);
    cv::Mat small;
    for (const auto& img : pair.source.images) {
      cv::resize(img(crop), small, cv::Size(width, height), 0, 0, cv::INTER_AREA);
      w.write(small);
    }
    w.finish();
  }
  const FaceModel model = FaceModel::load(FaceModel::default_path());
  prepare_target((dir / "clips" / "target.mp4").string(), (dir / "prepared").string(), model, detector);
}
}  // namespace

int main(int argc, char** argv) {
  int frames = 300, width = 640, height = 480, target_width = 0, target_height = 0;
  std::string stream = "on";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--stream")) stream = argv[i + 1];
    if (!std::strcmp(argv[i], "--frames")) frames = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--width")) width = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--height")) height = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--target-width")) target_width = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--target-height")) target_height = std::atoi(argv[i + 1]);
  }
  if (stream != "on" && stream != "off") {
    std::fprintf(stderr, "bench_daemon: --stream %s: expected on or off\n", stream.c_str());
    return 2;
  }
  try {
    const fs::path dir = fs::temp_directory_path() / ("facebooth-bench-daemon-" + std::to_string(getpid()));
    fs::create_directories(dir);
    LandmarkDetector detector;
    if (target_width > 0 && target_height > 0 && (target_width != width || target_height != height))
      write_clips_of_two_sizes(dir, width, height, target_width, target_height, frames, detector);
    else
      bench::write_fixture_clips(dir, width, height, frames, detector);
    std::FILE* f = std::fopen((dir / "presses.txt").c_str(), "w");
    std::fclose(f);

    daemon::Config cfg = daemon::parse_config(
        "[camera]\nspec = \"file:" + (dir / "clips" / "source.mp4").string() + "?pace=real\"\n[trigger]\nspec = \"script:" +
            (dir / "presses.txt").string() + "\"\n[targets]\nfolders = [\"" + (dir / "prepared").string() +
            "\"]\n[paths]\noutput = \"" + (dir / "output").string() + "\"\nstate = \"" + (dir / "state").string() +
            "\"\n[replay]\naudio = \"none\"\nstream = \"" + stream + "\"\n",
        "bench.toml");
    daemon::Daemon d(cfg);
    const double load_before = load_1min();
    const daemon::Job job = d.take_now();
    const double load_after = load_1min();
    if (job.state != daemon::Job::State::Done) {
      std::fprintf(stderr, "bench_daemon: take failed: %s\n", job.error.c_str());
      return 1;
    }
    const VideoInfo out = probe(job.output);
    const nlohmann::json j = {{"bench", "daemon"},
                              {"metric", "take_end_to_result_s"},
                              {"value", job.processing_s},
                              {"unit", "s"},
                              {"target_s", stream == "on" ? (target_width > 640 ? 2.0 : 1.0) : 3.0},  // the goal
                              {"stream", stream},
                              {"streamed", job.streamed},
                              {"load_1min_before", load_before},
                              {"load_1min_after", load_after},
                              {"take_frames", job.frames},
                              {"tracked_live", job.tracked_live},
                              {"output_frames", out.frame_count},
                              {"width", width},
                              {"height", height},
                              {"target_width", target_width > 0 ? target_width : width},
                              {"target_height", target_height > 0 ? target_height : height},
                              {"hardware_threads", std::thread::hardware_concurrency()}};
    std::printf("%s\n", j.dump().c_str());
    fs::remove_all(dir);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_daemon: %s\n", e.what());
    return 1;
  }
  return 0;
}
