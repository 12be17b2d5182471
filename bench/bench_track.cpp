// Benchmark of the on-the-fly tracker (§4): frames per second at 640×480 on
// one core, decode excluded, on a real clip (default: ../shared/media's d10,
// centre-cropped to 4:3 and scaled to 640×480). One JSON object per line.
//   bench_track [VIDEO] [MODEL_FILE]
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/track/track.h"

using namespace facebooth;
using Clock = std::chrono::steady_clock;

namespace {
// This thread's CPU time: what the tracker costs on one core, whatever else runs.
double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

int main(int argc, char** argv) try {
  const std::string video =
      argc > 1 ? argv[1] : std::string(FACEBOOTH_BENCH_SHARED) + "/media/clip_lp_d10_woman_selfie_talking.mp4";
  const FaceModel model = FaceModel::load(argc > 2 ? argv[2] : FaceModel::default_path());
  cv::setNumThreads(1);  // one core: OpenCV's own threads off too
  VideoReader reader(video);
  std::vector<Frame> frames;
  Frame f;
  while (reader.read(f) && frames.size() < 300) {
    const cv::Mat& im = f.image;
    const int h = std::min(im.rows, im.cols * 3 / 4), w = h * 4 / 3;
    cv::Mat out;
    cv::resize(im(cv::Rect((im.cols - w) / 2, (im.rows - h) / 2, w, h)), out, {640, 480}, 0, 0, cv::INTER_AREA);
    frames.push_back({out, f.pts_us, f.index});
  }
  LandmarkDetector detector;
  OnlineTracker tracker(model, detector.clone());
  std::vector<double> ms;
  const auto t0 = Clock::now();
  const double c0 = thread_cpu_s();
  size_t tracked = 0;
  for (const Frame& fr : frames) {
    const auto a = Clock::now();
    tracked += tracker.push(fr).tracked;
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
  }
  const double total = std::chrono::duration<double>(Clock::now() - t0).count();
  const double cpu = thread_cpu_s() - c0;
  std::vector<double> sorted(ms.begin() + 1, ms.end());  // frame 0 detects
  std::sort(sorted.begin(), sorted.end());
  const nlohmann::json j = {{"bench", "track"},
                            {"metric", "online_fps"},
                            {"value", static_cast<double>(frames.size()) / total},
                            {"unit", "fps"},
                            {"frames", frames.size()},
                            {"tracked", tracked},
                            {"median_ms", sorted[sorted.size() / 2]},
                            {"p95_ms", sorted[sorted.size() * 95 / 100]},
                            {"first_frame_ms", ms[0]},
                            {"cpu_fps", static_cast<double>(frames.size()) / cpu},
                            {"width", 640},
                            {"height", 480},
                            {"threads", 1},
                            {"video", video}};
  std::printf("%s\n", j.dump().c_str());
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_track: %s\n", e.what());
  return 1;
}
