// The parse figures of one result (pipeline/quality, parse_figures.h), as
// `facebooth eval` measures them, frame by frame: result frame t against
// target frame t (retime source→target or off). One JSON line with the
// figures (to_json's "source_hair", "occluders_kept", "brows", "specks",
// "target_inside", "skin_cast"),
// the eval seconds (with --cost also without the parse), and with --frames
// one line per measured frame.
//   bench_parse_figures RESULT --target T --source S [--frames] [--cost] [--debug DIR]
// T: a video or a folder from `facebooth prepare`; S: the source video (tracked here).
#include <chrono>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "pipeline/common/error.h"
#include "pipeline/quality/quality.h"
#include "pipeline/replay/replay.h"

using namespace facebooth;

namespace {

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

int main(int argc, char** argv) try {
  if (argc < 2) throw Error("bench_parse_figures", "usage: RESULT --target T --source S [--frames] [--debug DIR]");
  std::string target_arg, source_arg, debug;
  bool per_frame = false, cost = false;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw Error(a, "needs a value");
      return argv[++i];
    };
    if (a == "--target") target_arg = value();
    else if (a == "--source") source_arg = value();
    else if (a == "--debug") debug = value();
    else if (a == "--frames") per_frame = true;
    else if (a == "--cost") cost = true;
    else throw Error(a, "unknown option (--target, --source, --frames, --cost, --debug)");
  }
  if (target_arg.empty() || source_arg.empty()) throw Error("bench_parse_figures", "needs --target and --source");
  const FaceModel model = FaceModel::load(FaceModel::default_path());
  TrackedClip target, source;
  {
    const LandmarkDetector detector;
    target = load_target(target_arg, model, detector, true);
    source = load_source(source_arg, model, detector, nullptr, true);
  }
  QualityOptions o;
  o.identity_stride = 0;
  o.flicker = false;
  o.debug_dir = debug;
  const QualityClip t{target.video, &target.track, nullptr, std::nullopt};
  const QualityClip s{source.video, &source.track, nullptr, std::nullopt};
  // --cost: the evaluation without the parse first; the difference is the parse figures' cost.
  auto run = [&](bool parse) {
    o.parse = parse;
    const auto t0 = std::chrono::steady_clock::now();
    QualityReport r = evaluate_result(argv[1], t, &s, model, nullptr, o);
    return std::make_pair(r, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  };
  const double plain_s = cost ? run(false).second : std::nan("");
  const auto [r, parse_s] = run(true);
  const nlohmann::json q = to_json(r);
  nlohmann::json j = {{"bench", "parse_figures"}, {"result", argv[1]}, {"frames", r.frames},
                      {"eval_seconds", parse_s}, {"eval_seconds_without_parse", num(plain_s)},
                      {"parse", q.at("parse")}};
  for (const char* k : {"source_hair", "occluders_kept", "brows", "specks", "target_inside", "skin_cast"})
    if (q.contains(k)) j[k] = q.at(k);
  std::printf("%s\n", j.dump().c_str());
  if (per_frame)
    for (const auto& f : r.parse.per_frame) {
      const nlohmann::json l = {{"frame", f.index}, {"source_hair", f.source_hair}, {"source_hair_px", f.source_hair_px},
                                {"occluder_kept", num(f.occluder_kept)}, {"occluder_worst_side", num(f.occluder_worst_side)},
                                {"brow_presence", num(f.brow_presence)}, {"brows_showing", num(f.brows_showing)},
                                {"specks", f.specks}, {"target_inside", f.target_inside},
                                {"skin_cast", num(f.skin_cast)}};
      std::printf("%s\n", l.dump().c_str());
    }
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_parse_figures: %s\n", e.what());
  return 1;
}
