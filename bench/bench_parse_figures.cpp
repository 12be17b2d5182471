// The parse figures (pipeline/quality, quality.h) on a composite: result
// frame t against target frame t (retime off or source→target), with both
// clips tracked (or their tracks given) and parsed. One JSON line with the
// means, maxima and worst frames of: source hair in the composited skin,
// the target's occluders kept, brow presence of the result against the
// source's, specks.
//   bench_parse_figures RESULT SOURCE TARGET [--source-track F] [--target-track F] [--stride N]
// A track file that does not exist is written after tracking.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/quality/quality.h"
#include "pipeline/track/track.h"

using namespace facebooth;

namespace {

struct Clip {
  std::vector<Frame> frames;
  Track track;
};

Clip load(const std::string& video, const std::string& track_file, const FaceModel& model) {
  Clip c;
  if (!track_file.empty() && std::filesystem::exists(track_file)) {
    c.track = Track::load(track_file, &model);
    VideoReader r(video);
    for (Frame f; r.read(f);) c.frames.push_back(f);
  } else {
    LandmarkDetector det;
    c.track = track_video(video, model, det, {}, {}, nullptr, &c.frames);
    if (!track_file.empty()) c.track.save(track_file);
  }
  return c;
}

FaceInput input(const Clip& c, const FaceModel& model, size_t t) {
  FaceInput in;
  in.image = c.frames[t].image;
  in.xy = c.track.vertices_2d(model, t);
  std::array<cv::Point2f, 68> lm{};
  for (size_t i = 0; i < 68; ++i) lm[i] = c.track.frames[t].landmarks.pt[i];
  in.landmarks = lm;
  return in;
}

ParseModel model_of(const Clip& c, const FaceModel& model) {
  std::vector<FaceInput> seeds;
  const std::vector<size_t> refs = reference_frames(c.track, 8);
  for (size_t t : refs) seeds.push_back(input(c, model, t));
  return build_parse_model(seeds, &model.topology());
}

struct Stat {
  double sum = 0, max = -std::numeric_limits<double>::infinity();
  int64_t n = 0, worst = -1;
  bool low_is_bad = false;
  void add(double v, int64_t t) {
    if (!std::isfinite(v)) return;
    sum += v, ++n;
    const bool worse = low_is_bad ? (worst < 0 || v < max) : v > max;
    if (worse) max = v, worst = t;
  }
  nlohmann::json json() const {
    return {{"mean", n ? sum / n : 0}, {low_is_bad ? "min" : "max", n ? max : 0}, {"worst_frame", worst}, {"frames", n}};
  }
};

}  // namespace

int main(int argc, char** argv) try {
  if (argc < 4) throw Error("bench_parse_figures", "usage: RESULT SOURCE TARGET [--source-track F] [--target-track F] [--stride N]");
  std::string source_track, target_track;
  int stride = 1;
  for (int i = 4; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--source-track") source_track = v;
    else if (a == "--target-track") target_track = v;
    else if (a == "--stride") stride = std::max(1, std::stoi(v));
    else throw Error("bench_parse_figures", "unknown option " + a);
  }
  const FaceModel model = FaceModel::load(FaceModel::default_path());
  const Clip source = load(argv[2], source_track, model), target = load(argv[3], target_track, model);
  const ParseModel sm = model_of(source, model), tm = model_of(target, model);
  // The source's own brows: the median over its reference frames.
  FaceParser sp(sm, &model.topology());
  std::vector<double> src_brows;
  for (size_t t : reference_frames(source.track, 8)) {
    const FaceInput in = input(source, model, t);
    src_brows.push_back(brow_presence(in.image, *in.landmarks, sp.parse(in).labels).brows);
  }
  std::sort(src_brows.begin(), src_brows.end());
  const double source_brows = src_brows.empty() ? NAN : src_brows[src_brows.size() / 2];
  FaceParser tp(tm, &model.topology());
  Stat hair, kept, side, brow_ratio, above, specks;
  kept.low_is_bad = side.low_is_bad = brow_ratio.low_is_bad = true;
  VideoReader result(argv[1]);
  Frame r;
  for (size_t t = 0; result.read(r) && t < target.frames.size(); ++t) {
    if (!target.track.frames[t].tracked) {
      tp.reset();
      continue;
    }
    const FaceInput in = input(target, model, t);
    const FaceParse p = tp.parse(in);
    if (static_cast<int>(t) % stride) continue;
    const cv::Mat region = face_region_mask(model, target.track, t, r.image.size());
    const int64_t ti = static_cast<int64_t>(t);
    hair.add(source_hair_in_skin(r.image, p.labels, region, sm, tm).fraction, ti);
    const OccluderKept k = occluder_kept(r.image, in.image, p.labels, region);
    kept.add(k.kept, ti), side.add(k.worst_side, ti);
    const BrowPresence b = brow_presence(r.image, *in.landmarks, p.labels);
    brow_ratio.add(b.brows / source_brows, ti), above.add(b.above, ti);
    specks.add(static_cast<double>(count_specks(r.image, region, sm, tm).specks), ti);
  }
  const nlohmann::json j = {{"bench", "parse_figures"},
                            {"result", std::filesystem::path(argv[1]).filename().string()},
                            {"source_brows", source_brows},
                            {"target_glasses", tm.glasses},
                            {"source_hair_in_skin_fraction", hair.json()},
                            {"occluder_kept", kept.json()},
                            {"occluder_kept_worst_side", side.json()},
                            {"brows_vs_source", brow_ratio.json()},
                            {"above_brows", above.json()},
                            {"specks", specks.json()}};
  std::printf("%s\n", j.dump().c_str());
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_parse_figures: %s\n", e.what());
  return 1;
}
