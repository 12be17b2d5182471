// Benchmark of how believable the composites are: every ordered
// different-person pair of the six talking clips in ../shared/media (d10,
// vr_4, grid = swiz3n, d18, lwbsza with her fringe, d13 with his glasses) plus
// one same-person dubbing pair (d10 into itself), for the methods seam and
// classic: replay() with the defaults, then the quality evaluator
// (pipeline/quality) on the result. Each clip is tracked once and reused.
// One JSON object per pair × method:
//   {"bench":"quality","metric":"wall_seconds","value":…,"unit":"s","pair":"d10->vr_4","method":"seam",
//    "identity":{…},"artefacts_per_frame":…,"uncovered_total":…,"flicker":…,"seam_visibility":…,
//    "psnr_background":…,"psnr_face_vs_target":… (self pair only),"parse_figures":{"available":…},
//    "source_hair":{…},"occluders_kept":{…},"brows":{…},"specks":{…},"worst_frames":{…},"replay_metrics":{…}}
// replay_metrics carry the parse's fault figures (replay.h, ReplayOptions::flicker):
// source_foreign_composited_px (the source's hair in the composite) and
// target_occluder_kept / _worst_side (the target's glasses rims and hands kept);
// --parse off renders without the parse in the composite (the figures still measured).
// The evaluator's own parse figures (quality.h, parse_figures.h), from the
// result's pixels: "source_hair" (the source's hair on the target's skin),
// "occluders_kept", "brows" (missing against the source's, the target's
// showing), "specks", each with its worst frame in worst_frames.
// (worst frames: look at them with `facebooth eval RESULT … --debug DIR`, --keep keeps the results)
// value = replay + evaluation seconds of that pair × method (tracking excluded,
// reported once per clip as metric "track_seconds").
//   bench_quality [--pairs SUBSTR,…] [--methods seam,classic] [--stride N] [--core-rings N] [--parse on|off]
//                 [--media DIR] [--keep] [--stream on|off|both] [--seam-window W] [--seam-step S]
//                 [--retime-horizon H] [--colour-lookahead L] [--parse-span P]
// --pairs keeps the pairs whose name ("d10->vr_4", "d10->d10") contains one of
// the strings; results go to a temporary folder (removed unless --keep).
// --stream on|off|both: the streaming replay (StreamingReplay, the daemon's:
// the source fed frame by frame, sliding windows) instead of / beside
// replay() — a line each, "stream": true|false, the methods it cannot stream
// (classic) skipped; --seam-window W --seam-step S --retime-horizon H
// --colour-lookahead L --parse-span P set its windows (StreamOptions).
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include <unistd.h>

#include "pipeline/common/error.h"
#include "pipeline/identity/identity.h"
#include "pipeline/quality/quality.h"
#include "pipeline/replay/replay.h"

using namespace facebooth;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

struct Clip {
  std::string name, file;
};

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string x; std::getline(in, x, ',');)
    if (!x.empty()) out.push_back(x);
  return out;
}

double seconds(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

int main(int argc, char** argv) try {
  std::string media = std::string(FACEBOOTH_BENCH_SHARED) + "/media";
  std::vector<std::string> only, methods = {"seam", "classic"};
  int stride = 5;  // ~0.17 s a descriptor: every frame would add ~1 min a pair
  bool keep = false;
  int core_rings = ReplayOptions{}.core_rings;
  bool parse = ReplayOptions{}.parse;
  std::vector<bool> streams = {false};
  StreamOptions so;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw Error(a, "needs a value");
      return argv[++i];
    };
    if (a == "--pairs") only = split(value());
    else if (a == "--methods") methods = split(value());
    else if (a == "--stride") stride = std::stoi(value());
    else if (a == "--media") media = value();
    else if (a == "--keep") keep = true;
    else if (a == "--core-rings") core_rings = std::stoi(value());
    else if (a == "--parse") parse = value() != "off";
    else if (a == "--stream") {
      const std::string v = value();
      if (v != "on" && v != "off" && v != "both") throw Error("--stream " + v, "expected on, off or both");
      streams = v == "both" ? std::vector<bool>{false, true} : std::vector<bool>{v == "on"};
    } else if (a == "--seam-window") so.seam_window = std::stoi(value());
    else if (a == "--seam-step") so.seam_step = std::stoi(value());
    else if (a == "--retime-horizon") so.retime_horizon = std::stoi(value());
    else if (a == "--colour-lookahead") so.colour_lookahead = std::stoi(value());
    else if (a == "--parse-span") so.parse_span = std::stoi(value());
    else throw Error(a, "unknown option (--pairs, --methods, --stride, --core-rings, --parse, --media, --keep, --stream, "
                        "--seam-window, --seam-step, --retime-horizon, --colour-lookahead, --parse-span)");
  }
  const std::vector<Clip> clips = {{"d10", "clip_lp_d10_woman_selfie_talking.mp4"},
                                   {"vr_4", "clip_vr_4_woman_bluebg_talking.mp4"},
                                   {"grid", "clip_grid_swiz3n_man_bluebg_talking_lowres.mpg"},
                                   {"d18", "clip_lp_d18_man_greybg_expressions.mp4"},
                                   {"lwbsza", "clip_grid_lwbsza_olderwoman_bluebg_talking_lowres.mpg"},
                                   {"d13", "clip_lp_d13_man_glasses_phone_talking.mp4"}};
  std::vector<std::pair<size_t, size_t>> pairs;
  for (size_t s = 0; s < clips.size(); ++s)
    for (size_t t = 0; t < clips.size(); ++t)
      if (s != t) pairs.emplace_back(s, t);
  pairs.emplace_back(0, 0);  // same-person dubbing: d10 into itself
  auto name = [&](const std::pair<size_t, size_t>& p) { return clips[p.first].name + "->" + clips[p.second].name; };
  if (!only.empty()) {
    std::erase_if(pairs, [&](const auto& p) {
      for (const auto& o : only)
        if (name(p).find(o) != std::string::npos) return false;
      return true;
    });
  }

  const fs::path dir = fs::temp_directory_path() / ("facebooth-bench-quality-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const FaceModel model = FaceModel::load(FaceModel::default_path());
  const LandmarkDetector detector;
  std::optional<FaceDescriptorNet> net;
  std::string no_net;
  try {
    net.emplace();
  } catch (const Error& e) {
    no_net = e.what();
    std::fprintf(stderr, "bench_quality: no identity figures (%s)\n", e.what());
  }

  std::map<size_t, TrackedClip> tracked;  // each clip tracked once, frames kept for every pair
  auto clip = [&](size_t i) -> TrackedClip& {
    auto it = tracked.find(i);
    if (it != tracked.end()) return it->second;
    const auto t0 = Clock::now();
    TrackedClip c = load_target(media + "/" + clips[i].file, model, detector, true);
    c.load_frames();
    const nlohmann::json j = {{"bench", "quality"}, {"metric", "track_seconds"}, {"value", seconds(t0)}, {"unit", "s"},
                              {"clip", clips[i].name}, {"frames", c.frames.size()},
                              {"tracked", c.track.tracked_count()}};
    std::printf("%s\n", j.dump().c_str());
    std::fflush(stdout);
    return tracked.emplace(i, std::move(c)).first->second;
  };

  std::map<size_t, std::optional<FaceDescriptor>> references;  // each clip's reference descriptor, once
  auto reference = [&](size_t i) {
    auto it = references.find(i);
    if (it == references.end()) {
      const TrackedClip& c = clip(i);
      it = references.emplace(i, reference_descriptor({c.video, &c.track, &c.frames, std::nullopt}, *net)).first;
    }
    return it->second;
  };

  for (const auto& p : pairs) {
    TrackedClip& source = clip(p.first);
    TrackedClip& target = clip(p.second);
    for (const std::string& m : methods)
    for (const bool stream : streams) {
      const auto t0 = Clock::now();
      ReplayOptions o;
      o.quiet = true;
      o.method = parse_blend_method(m);
      o.core_rings = core_rings;
      o.parse = parse;
      o.flicker = true;  // replay's own figure beside eval's
      if (stream && !stream_unsupported(o).empty()) continue;
      const std::string out = (dir / (clips[p.first].name + "_" + clips[p.second].name + "_" + m +
                                      (stream ? "_stream" : "") + ".mp4")).string();
      const ReplayResult rr = stream ? stream_replay_file(source, target, out, o, so, model)
                                     : replay(source, target, out, o, model);
      const double replay_s = seconds(t0);
      QualityOptions qo;
      qo.identity_stride = stride;
      QualityClip s{source.video, &source.track, &source.frames, std::nullopt};
      QualityClip t{target.video, &target.track, &target.frames, std::nullopt};
      if (net) s.reference = reference(p.first), t.reference = reference(p.second);
      const auto te = Clock::now();
      QualityReport r = evaluate_result(out, t, &s, model, net ? &*net : nullptr, qo);
      if (!net) r.identity_note = no_net;
      const nlohmann::json q = to_json(r);
      nlohmann::json j = {{"bench", "quality"},
                          {"metric", "wall_seconds"},
                          {"value", seconds(t0)},
                          {"unit", "s"},
                          {"pair", name(p)},
                          {"method", m}, {"core_rings", core_rings}, {"parse", parse}, {"stream", stream},
                          {"frames", rr.frames},
                          {"replay_seconds", replay_s},
                          {"eval_seconds", seconds(te)},
                          {"identity", q.at("identity")},
                          {"artefacts_per_frame", q.at("artefacts").at("per_frame")},
                          {"artefacts_total", q.at("artefacts").at("total")},
                          {"uncovered_per_frame", q.at("uncovered").at("per_frame")},
                          {"uncovered_total", q.at("uncovered").at("total")},
                          {"flicker", q.at("flicker")},
                          {"seam_visibility", q.at("seam_visibility").at("mean")},
                          {"psnr_background", q.at("psnr_background").at("pooled")},
                          {"psnr_background_min", q.at("psnr_background").at("min")},
                          {"parse_figures", q.at("parse")},
                          {"worst_frames",
                           {{"artefacts", r.artefacts_worst_frame}, {"uncovered", r.uncovered_worst_frame},
                            {"seam", r.seam_worst_frame}, {"background", r.psnr_background_worst_frame},
                            {"flicker", r.flicker_worst_frame}, {"identity", r.identity_worst_frame},
                            {"source_foreign", rr.metrics.count("source_foreign_worst_frame")
                                                   ? rr.metrics.at("source_foreign_worst_frame") : -1.0},
                            {"target_occluder", rr.metrics.count("target_occluder_worst_frame")
                                                    ? rr.metrics.at("target_occluder_worst_frame") : -1.0},
                            {"source_hair", r.parse.source_hair.worst_frame},
                            {"occluders_kept", r.parse.occluder_worst_side.worst_frame},
                            {"brows_missing", r.parse.brow_presence.worst_frame},
                            {"brows_showing", r.parse.brows_showing.worst_frame},
                            {"specks", r.parse.specks.worst_frame},
                            {"target_inside", r.parse.target_inside.worst_frame},
                            {"skin_cast", r.parse.skin_cast.worst_frame}}},
                          {"replay_metrics", rr.metrics}};
      for (const char* k : {"source_hair", "occluders_kept", "brows", "specks", "target_inside", "skin_cast"})  // the parse figures (eval's)
        if (q.contains(k)) j[k] = q.at(k);
      if (p.first == p.second) j["psnr_face_vs_target"] = q.at("psnr_face_vs_target");
      if (stream)
        j["stream_options"] = {{"seam_window", so.seam_window}, {"seam_step", so.seam_step},
                               {"retime_horizon", so.retime_horizon}, {"colour_lookahead", so.colour_lookahead},
                               {"parse_span", so.parse_span}};
      std::printf("%s\n", j.dump().c_str());
      std::fflush(stdout);
    }
  }
  if (!keep) fs::remove_all(dir);
  else std::fprintf(stderr, "bench_quality: results in %s\n", dir.c_str());
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_quality: %s\n", e.what());
  return 1;
}
