// The live composite preview's face parse (composite_preview.h) on real
// footage (../shared/media; registered only when it exists): lwbsza's grey
// fringe kept out of vr_4, d13's glasses rims kept in front of the new face,
// and what the target's front parts cost in memory at 640×480 and 1080p.
// Each target is prepared (tracked) into a temporary folder, removed at the
// end; each source is tracked on the fly, as the kiosk's tracker does, and
// every tracked frame composited by two previews, the parse on and off.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "firmware-app/daemon/composite_preview.h"
#include "pipeline/media/media.h"
#include "pipeline/parse/parse.h"
#include "pipeline/quality/quality.h"
#include "pipeline/replay/replay.h"
#include "pipeline/track/track.h"

using namespace facebooth;
using namespace facebooth::daemon;
namespace fs = std::filesystem;

namespace {

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}

std::string media(const std::string& name) { return std::string(FACEBOOTH_SHARED_DIR) + "/media/" + name; }

// A temporary folder of this test, removed with the object.
struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name)
      : path(fs::temp_directory_path() / ("facebooth-test-preview-" + name + "-" + std::to_string(getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string operator/(const std::string& f) const { return (path / f).string(); }
};

// The first `frames` frames of a clip, scaled to fit `size` and centred on
// black (size empty: as they are), written as a clip.
void write_clip(const std::string& in, const std::string& out, int frames, cv::Size size = {}) {
  VideoReader r(in);
  VideoWriterOptions o;
  o.fps = r.info().fps > 0 ? r.info().fps : 30;
  std::optional<VideoWriter> w;
  Frame f;
  for (int n = 0; n < frames && r.read(f); ++n) {
    cv::Mat img = f.image;
    if (!size.empty()) {
      const double s = std::min(static_cast<double>(size.width) / img.cols, static_cast<double>(size.height) / img.rows);
      cv::Mat fit;
      cv::resize(img, fit, cv::Size(), s, s, s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
      cv::Mat canvas = cv::Mat::zeros(size, CV_8UC3);
      fit.copyTo(canvas(cv::Rect((size.width - fit.cols) / 2, (size.height - fit.rows) / 2, fit.cols, fit.rows)));
      img = canvas;
    }
    if (!w) w.emplace(out, img.cols, img.rows, o);
    w->write(img);
  }
  REQUIRE(w);
  w->finish();
}

struct Tracked {
  std::vector<cv::Mat> images;
  std::vector<FaceState> states;
  std::vector<Eigen::VectorXf> identity;  // the tracker's identity after each frame
  Track track;                             // all of it, with the last identity
};

// A clip's first `frames` frames tracked on the fly (the kiosk's OnlineTracker).
Tracked track_live(const std::string& clip, int frames) {
  Tracked t;
  VideoReader reader(clip);
  OnlineTracker tracker(model(), LandmarkDetector(FACEBOOTH_DLIB_LANDMARKS));
  Frame f;
  for (int i = 0; i < frames && reader.read(f); ++i) {
    f.index = i;
    t.images.push_back(f.image);
    t.states.push_back(tracker.push(f));
    t.identity.push_back(tracker.identity());
  }
  t.track = tracker.track();
  return t;
}

std::string prepared(const TempDir& dir, const std::string& clip, const std::string& name) {
  const std::string out = dir / name;
  prepare_target(clip, out, model(), LandmarkDetector(FACEBOOTH_DLIB_LANDMARKS));
  return out;
}

std::vector<cv::Mat> decode(const std::string& prepared_dir, int max_frames) {
  const Track track = Track::load((fs::path(prepared_dir) / "target.json").string(), &model());
  std::vector<cv::Mat> out;
  VideoReader r(prepared_clip_path(prepared_dir, track.video));
  Frame f;
  while (static_cast<int>(out.size()) < max_frames && r.read(f)) out.push_back(f.image);
  return out;
}

// For people: FACEBOOTH_TEST_DEBUG_DIR gets the chosen composites as PNGs,
// and the face (`box`, padded by half) at 3× zoom.
void keep_png(const std::string& name, const cv::Mat& img, cv::Rect2f box) {
  const char* dir = std::getenv("FACEBOOTH_TEST_DEBUG_DIR");
  if (!dir) return;
  cv::imwrite(std::string(dir) + "/" + name + ".png", img);
  const cv::Rect crop = cv::Rect(cv::Rect2f(box.x - box.width / 2, box.y - box.height / 2, 2 * box.width, 2 * box.height)) &
                        cv::Rect(0, 0, img.cols, img.rows);
  cv::Mat zoom;
  cv::resize(img(crop), zoom, cv::Size(), 3, 3, cv::INTER_NEAREST);
  cv::imwrite(std::string(dir) + "/" + name + "_zoom.png", zoom);
}

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string l;
  in >> l;
  return l;
}

// CV_8U: 255 where every channel of a and b is within 8 levels.
cv::Mat near(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  std::vector<cv::Mat> c;
  cv::split(d, c);
  return (c[0] <= 8) & (c[1] <= 8) & (c[2] <= 8);
}

void print_timing(const char* what, const CompositeTiming& t) {
  const double n = static_cast<double>(std::max<int64_t>(1, t.composited));
  std::printf("preview %s: ms a composite: align %.1f colour %.1f blend %.1f parse %.1f (%lld composites; load %s)\n",
              what, t.align_ms / n, t.colour_ms / n, t.blend_ms / n, t.parse_ms / n,
              static_cast<long long>(t.composited), load_average().c_str());
}

}  // namespace

TEST_CASE("composite preview on real clips: lwbsza's fringe stays out of vr_4", "[daemon][kiosk][shared]") {
  TempDir dir("fringe");
  const std::string target = prepared(dir, media("clip_vr_4_woman_bluebg_talking.mp4"), "vr_4");
  const Tracked src = track_live(media("clip_grid_lwbsza_olderwoman_bluebg_talking_lowres.mpg"), 75);
  const std::vector<cv::Mat> tframes = decode(target, 75);
  const Track ttrack = Track::load((fs::path(target) / "target.json").string(), &model());

  CompositePreview on(model()), off(model(), "face", false);
  on.set_target(target);
  off.set_target(target);
  int64_t foreign_on = 0, foreign_off = 0, fringe = 0, fringe_target_on = 0, fringe_target_off = 0;
  int frames = 0;
  CompositeTiming t_on, t_off;
  for (size_t k = 0; k < src.images.size(); ++k) {
    if (!src.states[k].tracked) continue;
    CompositeFaults fon, foff;
    const auto idx = static_cast<int64_t>(k);
    const cv::Mat a = on.compose(src.images[k], src.states[k], src.identity[k], idx, &t_on, &fon);
    const cv::Mat b = off.compose(src.images[k], src.states[k], src.identity[k], idx, &t_off, &foff);
    if (!fon.visitor_model || foff.source_foreign < 0) continue;
    foreign_on += fon.source_foreign;
    foreign_off += foff.source_foreign;
    // Where her fringe entered the composite without the parse: with it, the
    // target's own forehead there (every channel within 8 levels)?
    const cv::Mat& t = tframes[k % tframes.size()];
    const cv::Mat where = foff.source_foreign_mask & foff.region;
    fringe += cv::countNonZero(where);
    fringe_target_on += cv::countNonZero(where & near(a, t));
    fringe_target_off += cv::countNonZero(where & near(b, t));
    ++frames;
    if (k == 40 || k == 60) {
      const cv::Rect2f box = box_from_landmarks(ttrack.frames[k % tframes.size()].landmarks);
      keep_png("lwbsza_vr4_" + std::to_string(k) + "_parse_on", a, box);
      keep_png("lwbsza_vr4_" + std::to_string(k) + "_parse_off", b, box);
    }
  }
  REQUIRE(frames >= 40);  // the model exists after her first 9 tracked frames
  const double share_on = static_cast<double>(fringe_target_on) / static_cast<double>(fringe);
  const double share_off = static_cast<double>(fringe_target_off) / static_cast<double>(fringe);
  std::printf("preview lwbsza -> vr_4, %d frames with her parse model: her foreign pixels composited a frame %.0f "
              "(parse off) -> %.0f (on); of those pixels, the target's own there %.2f -> %.2f\n",
              frames, static_cast<double>(foreign_off) / frames, static_cast<double>(foreign_on) / frames, share_off,
              share_on);
  print_timing("lwbsza -> vr_4, parse off", t_off);
  print_timing("lwbsza -> vr_4, parse on", t_on);
  // Her fringe is there to be kept out: thousands of pixels a frame without the parse.
  CHECK(foreign_off > 1000 * frames);
  CHECK(foreign_on == 0);
  CHECK(share_on > 0.95);
  CHECK(share_off < 0.3);
}

TEST_CASE("composite preview on real clips: d13's glasses rims stay in front", "[daemon][kiosk][shared]") {
  TempDir dir("rims");
  write_clip(media("clip_lp_d13_man_glasses_phone_talking.mp4"), dir / "d13.mp4", 45);
  const std::string target = prepared(dir, dir / "d13.mp4", "d13");
  const Tracked src = track_live(media("clip_vr_4_woman_bluebg_talking.mp4"), 45);
  const std::vector<cv::Mat> tframes = decode(target, 45);
  const Track ttrack = Track::load((fs::path(target) / "target.json").string(), &model());
  // The rims measured on the test's own parse of each target frame (as
  // replay's figures: his model from 8 of his frames at 64 px an eye distance).
  auto input = [&](size_t t) {
    FaceInput in;
    in.image = tframes[t];
    in.xy = ttrack.vertices_2d(model(), t);
    in.landmarks = ttrack.frames[t].landmarks.pt;
    return in;
  };
  std::vector<FaceInput> seeds;
  for (size_t t = 0; t < tframes.size(); t += 5)
    if (ttrack.frames[t].tracked) seeds.push_back(input(t));
  ParseOptions po;
  po.pixels_per_iod = 64;
  const ParseModel tmodel = build_parse_model(seeds, &model().topology(), po);
  REQUIRE(tmodel.glasses);

  CompositePreview on(model()), off(model(), "face", false);
  on.set_target(target);
  off.set_target(target);
  double kept_on = 0, kept_off = 0, own_on = 0, worst_on = 1, worst_off = 1;
  int frames = 0;
  CompositeTiming t_on, t_off;
  for (size_t k = 0; k < src.images.size(); ++k) {
    const size_t j = k % tframes.size();
    if (!src.states[k].tracked || !ttrack.frames[j].tracked) continue;
    CompositeFaults fon, foff;
    const auto idx = static_cast<int64_t>(k);
    const cv::Mat a = on.compose(src.images[k], src.states[k], src.identity[k], idx, &t_on, &fon);
    const cv::Mat b = off.compose(src.images[k], src.states[k], src.identity[k], idx, &t_off, &foff);
    const cv::Mat& t = tframes[j];
    const cv::Mat rims = rim_labels(parse_face(tmodel, &model().topology(), input(j), po), t);
    const OccluderKept ka = occluder_kept(a, t, rims, fon.region), kb = occluder_kept(b, t, rims, foff.region);
    if (ka.pixels < 50 || kb.pixels < 50) continue;  // too little of the rims inside the composited region
    kept_on += ka.kept;
    kept_off += kb.kept;
    own_on += fon.target_rims_kept;
    worst_on = std::min(worst_on, ka.worst_side);
    worst_off = std::min(worst_off, kb.worst_side);
    ++frames;
    if (k == 20 || k == 40) {
      const cv::Rect2f box = box_from_landmarks(ttrack.frames[j].landmarks);
      keep_png("vr4_d13_" + std::to_string(k) + "_parse_on", a, box);
      keep_png("vr4_d13_" + std::to_string(k) + "_parse_off", b, box);
    }
  }
  REQUIRE(frames >= 30);
  kept_on /= frames;
  kept_off /= frames;
  own_on /= frames;
  std::printf("preview vr_4 -> d13, %d frames: his rims kept %.2f (parse off) -> %.2f (on; %.2f by the preview's own "
              "figure); worse side's worst frame %.2f -> %.2f\n",
              frames, kept_off, kept_on, own_on, worst_off, worst_on);
  print_timing("vr_4 -> d13, parse off", t_off);
  print_timing("vr_4 -> d13, parse on", t_on);
  CHECK(kept_on >= 0.85);
  CHECK(kept_off < 0.5);
  CHECK(worst_on >= 0.6);
}

TEST_CASE("composite preview on real clips: the target's front parts cost a fraction of its frames", "[daemon][kiosk][shared]") {
  TempDir dir("memory");
  for (const cv::Size size : {cv::Size(640, 480), cv::Size(1920, 1080)}) {
    const std::string name = std::to_string(size.width) + "x" + std::to_string(size.height);
    write_clip(media("clip_vr_4_woman_bluebg_talking.mp4"), dir / (name + ".mp4"), 30, size);
    const std::string target = prepared(dir, dir / (name + ".mp4"), name);
    CompositePreview p(model()), plain(model(), "face", false);
    const auto t0 = std::chrono::steady_clock::now();
    p.set_target(target);
    const auto t1 = std::chrono::steady_clock::now();
    plain.set_target(target);
    const auto t2 = std::chrono::steady_clock::now();
    std::printf("preview target vr_4 fitted into %s: set_target %.0f ms with the parse, %.0f ms without (30 frames; load %s)\n",
                name.c_str(), std::chrono::duration<double, std::milli>(t1 - t0).count(),
                std::chrono::duration<double, std::milli>(t2 - t1).count(), load_average().c_str());
    const double frame_bytes = 3.0 * size.area();
    const double per_frame = static_cast<double>(p.target_parse_bytes()) / p.target_frames();
    std::printf("preview target vr_4 fitted into %s: front parts %.0f KB a frame, %.1f MB for 150 frames "
                "(the frames themselves %.0f MB)\n",
                name.c_str(), per_frame / 1024, 150 * per_frame / 1e6, 150 * frame_bytes / 1e6);
    REQUIRE(p.target_frames() == 30);
    CHECK(per_frame > 0);
    CHECK(per_frame < 0.25 * frame_bytes);
  }
}
