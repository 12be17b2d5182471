// Benchmark of `replay` (§4–6 end to end): a source into a prepared target of
// the same size and length, split by stage, with peak RSS. Inputs are made
// from ../shared/media clips (d10 as source, vr_4 looped back and forth as
// target), centre-cropped to the variant's aspect and scaled. Variants:
// 640×480, 1280×720 and 1920×1080, 5 / 10 / 20 s at 30 fps, or with ":wide"
// the clips at their own scale centred on a grey frame (a film's wide shot:
// vr_4's face ~200 px in a 1920×1080 frame); each runs in a
// child process of its own, so its peak RSS is that replay's, not the
// earlier variants'. One JSON object per variant, with the load average
// (1 min) before and after.
//   value:     wall seconds from loading the prepared target to the result
//              (source tracking included, as the CLI's replay does it)
//   replay_s:  replay() alone (source already tracked: the daemon's case)
//   cpu_s:     the measured process's CPU seconds over the same span (all threads)
//   peak_rss_mb: the measured process's (the inputs and the prepared target
//              are made in another child before it)
//   bench_replay [--variants 640x480:10,1920x1080:10:wide,...] [--keep] [--keep-aligned-mb N] [SOURCE_CLIP TARGET_CLIP]
//   (--keep-aligned-mb: ReplayOptions::keep_aligned_bytes, default 192)
//   (--keep: leave each variant's folder — source.mp4, target.mp4, prepared/,
//   out.mp4 — in the temporary directory and print its path, for profiling)
//   (default: 640x480:5, 640x480:10, 640x480:20, 1280x720:5, 1280x720:10, 1280x720:20,
//   1920x1080:5, 1920x1080:10, 1920x1080:20)
#include <malloc.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "pipeline/common/error.h"
#include "pipeline/common/malloc_arenas.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"

using namespace facebooth;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

struct Variant {
  int width = 640, height = 480;
  double seconds = 10;
  bool wide = false;  // the clips at their own scale, centred on a grey frame (a wide shot)
  std::string name() const {
    std::ostringstream s;
    s << width << "x" << height << ":" << seconds << (wide ? ":wide" : "");
    return s.str();
  }
};

Variant parse_variant(const std::string& s) {
  Variant v;
  char x = 0, colon = 0;
  std::istringstream in(s);
  std::string rest;
  if (!(in >> v.width >> x >> v.height >> colon >> v.seconds) || x != 'x' || colon != ':' || v.width <= 0 ||
      v.height <= 0 || (v.width & 1) || (v.height & 1) || v.seconds <= 0 || (std::getline(in, rest), rest != "" && rest != ":wide"))
    throw Error("--variants " + s, "expected WxH:SECONDS[:wide] with even W and H, e.g. 640x480:10 or 1920x1080:10:wide");
  v.wide = rest == ":wide";
  return v;
}

// `frames` frames of w×h, looped back and forth if short: the clip
// centre-cropped to w:h and scaled, or (wide) at its own scale — scaled down
// only to fit — centred on a grey frame, as a face in a film's wide shot.
std::string make_input(const std::string& clip, const std::string& out, int w, int h, int frames, bool wide) {
  VideoReader r(clip);
  std::vector<cv::Mat> decoded;
  Frame f;
  while (r.read(f)) {
    const cv::Mat& im = f.image;
    cv::Mat o;
    if (wide) {
      const double k = std::min({1.0, static_cast<double>(w) / im.cols, static_cast<double>(h) / im.rows});
      cv::Mat fit = im;
      if (k < 1) cv::resize(im, fit, {}, k, k, cv::INTER_AREA);
      o = cv::Mat(h, w, CV_8UC3, cv::Scalar(64, 64, 64));
      fit.copyTo(o(cv::Rect((w - fit.cols) / 2, (h - fit.rows) / 2, fit.cols, fit.rows)));
    } else {
      const int ch = std::min(im.rows, im.cols * h / w), cw = ch * w / h;
      cv::resize(im(cv::Rect((im.cols - cw) / 2, (im.rows - ch) / 2, cw, ch)), o, {w, h}, 0, 0, cv::INTER_AREA);
    }
    decoded.push_back(o);
  }
  if (decoded.size() < 2) throw Error(clip, "needs at least 2 frames");
  VideoWriterOptions vo;
  vo.fps = 30;
  VideoWriter wr(out, w, h, vo);
  for (int k = 0; k < frames; ++k) {
    const int n = static_cast<int>(decoded.size()), p = k % (2 * n - 2);
    wr.write(decoded[static_cast<size_t>(p < n ? p : 2 * n - 2 - p)]);
  }
  wr.finish();
  return out;
}

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}

double load_1min() {
  std::ifstream in("/proc/loadavg");
  double l = -1;
  in >> l;
  return l;
}

double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// The variant's inputs and prepared target, in a child process of their own
// (the looped input holds the clip decoded): not in the measured one.
int make_variant(const Variant& v, const fs::path& dir, const std::string& src_clip, const std::string& tgt_clip) {
  const int frames = static_cast<int>(std::lround(v.seconds * 30));
  make_input(src_clip, (dir / "source.mp4").string(), v.width, v.height, frames, v.wide);
  const std::string tgt = make_input(tgt_clip, (dir / "target.mp4").string(), v.width, v.height, frames, v.wide);
  const FaceModel model = FaceModel::load(FaceModel::default_path());
  const LandmarkDetector detector;
  prepare_target(tgt, (dir / "prepared").string(), model, detector);
  return 0;
}

// One variant's replay, in this (child) process: prints its JSON line.
int run_variant(const Variant& v, const fs::path& dir, size_t keep_aligned_bytes) {
  const std::string src = (dir / "source.mp4").string();
  const FaceModel model = FaceModel::load(FaceModel::default_path());
  auto detector = std::make_unique<const LandmarkDetector>();
  const double rss_before = peak_rss_mb();
  const double load_before = load_1min();
  const double cpu0 = cpu_seconds();
  const auto t0 = Clock::now();
  TrackedClip target = load_target((dir / "prepared").string(), model, *detector, true);
  const auto t1 = Clock::now();
  TrackedClip source = load_source(src, model, *detector, nullptr, true);
  const double track_s = std::chrono::duration<double>(Clock::now() - t1).count();
  // As `facebooth replay` does: replay() needs no landmark predictor, so it goes back first.
  detector.reset();
  malloc_trim(0);
  ReplayOptions o;
  o.quiet = true;
  o.keep_aligned_bytes = keep_aligned_bytes;
  const auto t2 = Clock::now();
  const ReplayResult r = replay(source, target, (dir / "out.mp4").string(), o, model);
  const auto t3 = Clock::now();
  const double total = std::chrono::duration<double>(t3 - t0).count();
  nlohmann::json stages = r.stage_seconds;
  stages["track"] = track_s;
  const nlohmann::json j = {{"bench", "replay"},
                            {"variant", v.name()},
                            {"metric", "wall_seconds"},
                            {"value", total},
                            {"unit", "s"},
                            {"replay_s", std::chrono::duration<double>(t3 - t2).count()},
                            {"frames", r.frames},
                            {"stage_seconds", stages},
                            {"cpu_s", cpu_seconds() - cpu0},
                            {"peak_rss_mb", peak_rss_mb()},
                            {"rss_before_mb", rss_before},
                            {"keep_aligned_mb", static_cast<double>(keep_aligned_bytes) / (1 << 20)},
                            {"kept_aligned_frames", r.metrics.count("kept_aligned_frames") ? r.metrics.at("kept_aligned_frames") : 0.0},
                            {"kept_aligned_mb", r.metrics.count("kept_aligned_mb") ? r.metrics.at("kept_aligned_mb") : 0.0},
                            {"width", v.width},
                            {"height", v.height},
                            {"seconds", v.seconds},
                            {"load_1min_before", load_before},
                            {"load_1min_after", load_1min()}};
  std::printf("%s\n", j.dump().c_str());
  std::fflush(stdout);
  return 0;
}

// Runs f in a child process; true if it exited 0.
template <class F>
bool in_child(const std::string& what, F f) {
  std::fflush(stdout);
  const pid_t pid = fork();
  if (pid < 0) throw Error("bench_replay", "fork failed");
  if (pid == 0) {
    int rc = 1;
    try {
      rc = f();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "bench_replay: %s: %s\n", what.c_str(), e.what());
    }
    std::fflush(stdout);
    _exit(rc);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

}  // namespace

int main(int argc, char** argv) try {
  limit_malloc_arenas();  // as facebooth's main() does, before any thread (the children inherit it)
  const std::string shared = FACEBOOTH_BENCH_SHARED;
  std::vector<Variant> variants;
  std::vector<std::string> clips;
  bool keep = false;
  size_t keep_aligned = ReplayOptions{}.keep_aligned_bytes;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--keep-aligned-mb") && i + 1 < argc) {
      keep_aligned = static_cast<size_t>(std::max(0, std::atoi(argv[++i]))) << 20;
      continue;
    }
    if (!std::strcmp(argv[i], "--keep")) {
      keep = true;
      continue;
    }
    if (!std::strcmp(argv[i], "--variants") && i + 1 < argc) {
      std::stringstream list(argv[++i]);
      for (std::string item; std::getline(list, item, ',');) variants.push_back(parse_variant(item));
    } else {
      clips.emplace_back(argv[i]);
    }
  }
  if (variants.empty())
    for (const char* d : {"640x480:5", "640x480:10", "640x480:20", "1280x720:5", "1280x720:10", "1280x720:20",
                          "1920x1080:5", "1920x1080:10", "1920x1080:20"})
      variants.push_back(parse_variant(d));
  if (!clips.empty() && clips.size() != 2) throw Error("bench_replay", "give both SOURCE_CLIP and TARGET_CLIP, or neither");
  const std::string src_clip = clips.empty() ? shared + "/media/clip_lp_d10_woman_selfie_talking.mp4" : clips[0];
  const std::string tgt_clip = clips.empty() ? shared + "/media/clip_vr_4_woman_bluebg_talking.mp4" : clips[1];
  int failed = 0;
  for (const Variant& v : variants) {
    const fs::path dir = fs::temp_directory_path() / ("facebooth-bench-replay-" + std::to_string(v.width) + "x" +
                                                      std::to_string(v.height) + "-" +
                                                      std::to_string(std::lround(v.seconds * 1000)) + "-" +
                                                      std::to_string(getpid()));
    fs::create_directories(dir);
    std::fprintf(stderr, "bench_replay: %s: making the inputs and the prepared target\n", v.name().c_str());
    const bool ok = in_child(v.name(), [&] { return make_variant(v, dir, src_clip, tgt_clip); }) &&
                    in_child(v.name(), [&] { return run_variant(v, dir, keep_aligned); });
    if (!ok) ++failed;
    if (keep)
      std::fprintf(stderr, "bench_replay: %s: kept %s\n", v.name().c_str(), dir.c_str());
    else
      fs::remove_all(dir);
  }
  return failed ? 1 : 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_replay: %s\n", e.what());
  return 1;
}
