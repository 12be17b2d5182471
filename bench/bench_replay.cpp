// Benchmark of `replay` (§4–6 end to end): a 10 s 640×480 source into a
// prepared 10 s 640×480 target, split by stage, and peak RSS. Inputs are made
// from ../shared/media clips (d10 as source, vr_4 looped as target),
// centre-cropped to 4:3 and scaled. One JSON object per line.
//   bench_replay [SOURCE_CLIP TARGET_CLIP]
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"

using namespace facebooth;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {
// 300 frames at 640×480: the clip centre-cropped to 4:3, looped back and forth if short.
std::string make_input(const std::string& clip, const std::string& out) {
  VideoReader r(clip);
  std::vector<cv::Mat> frames;
  Frame f;
  while (r.read(f)) {
    const cv::Mat& im = f.image;
    const int h = std::min(im.rows, im.cols * 3 / 4), w = h * 4 / 3;
    cv::Mat o;
    cv::resize(im(cv::Rect((im.cols - w) / 2, (im.rows - h) / 2, w, h)), o, {640, 480}, 0, 0, cv::INTER_AREA);
    frames.push_back(o);
  }
  VideoWriterOptions vo;
  vo.fps = 30;
  VideoWriter wr(out, 640, 480, vo);
  for (int k = 0; k < 300; ++k) {
    const int n = static_cast<int>(frames.size()), p = k % (2 * n - 2);
    wr.write(frames[static_cast<size_t>(p < n ? p : 2 * n - 2 - p)]);
  }
  wr.finish();
  return out;
}
double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}
}  // namespace

int main(int argc, char** argv) try {
  const std::string shared = FACEBOOTH_BENCH_SHARED;
  const std::string src_clip = argc > 2 ? argv[1] : shared + "/media/clip_lp_d10_woman_selfie_talking.mp4";
  const std::string tgt_clip = argc > 2 ? argv[2] : shared + "/media/clip_vr_4_woman_bluebg_talking.mp4";
  const fs::path dir = fs::temp_directory_path() / "facebooth-bench-replay";
  fs::create_directories(dir);
  const std::string src = make_input(src_clip, (dir / "source.mp4").string());
  const std::string tgt = make_input(tgt_clip, (dir / "target.mp4").string());
  const FaceModel model = FaceModel::load(FaceModel::default_path());
  const LandmarkDetector detector;
  prepare_target(tgt, (dir / "prepared").string(), model, detector);
  const double rss_before = peak_rss_mb();
  const auto t0 = Clock::now();
  TrackedClip target = load_target((dir / "prepared").string(), model, detector, true);
  const auto t1 = Clock::now();
  TrackedClip source = load_source(src, model, detector, nullptr, true);
  const double track_s = std::chrono::duration<double>(Clock::now() - t1).count();
  ReplayOptions o;
  o.quiet = true;
  const ReplayResult r = replay(source, target, (dir / "out.mp4").string(), o, model);
  const double total = std::chrono::duration<double>(Clock::now() - t0).count();
  nlohmann::json stages = r.stage_seconds;
  stages["track"] = track_s;
  const nlohmann::json j = {{"bench", "replay"},         {"metric", "wall_seconds"},
                            {"value", total},            {"unit", "s"},
                            {"frames", r.frames},        {"stage_seconds", stages},
                            {"peak_rss_mb", peak_rss_mb()}, {"rss_after_prepare_mb", rss_before},
                            {"width", 640},              {"height", 480}};
  std::printf("%s\n", j.dump().c_str());
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_replay: %s\n", e.what());
  return 1;
}
