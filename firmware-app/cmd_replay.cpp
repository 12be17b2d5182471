// `facebooth prepare`, `replay`, `align` and `eval`: the pipeline of
// pipeline/replay from the command line (the daemon calls the same replay()).
#include <malloc.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "firmware-app/commands.h"
#include "pipeline/align/align.h"
#include "pipeline/blend/blend.h"
#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/common/progress.h"
#include "pipeline/common/same_file.h"
#include "pipeline/identity/identity.h"
#include "pipeline/media/media.h"
#include "pipeline/quality/quality.h"
#include "pipeline/replay/replay.h"
#include "pipeline/seam/seam.h"

namespace facebooth::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct ReplayArgs {
  CommonArgs c;
  std::string source, target, output, mask = "face", retime = "source", audio = "target", method = "seam", debug;
  std::vector<int> debug_frames;
  std::string colour = "auto";
  std::string parse = "on";
  std::string membrane = "ratio";
  int core_rings = 1;
  int crf = 18;
  std::string stream = "off";
  bool json = false, compare = false;
};

json result_json(const ReplayResult& r) {
  return {{"output", r.output}, {"frames", r.frames}, {"stage_seconds", r.stage_seconds}, {"metrics", r.metrics},
          {"retime_cost", r.retime.cost}};
}

std::string with_suffix(const std::string& path, const std::string& suffix) {
  fs::path p(path);
  return (p.parent_path() / (p.stem().string() + "." + suffix + p.extension().string())).string();
}

void run_replay(const ReplayArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  // No output may replace an input: checked before the model loads or anything is tracked.
  std::vector<std::string> inputs = target_inputs(a.target);
  inputs.push_back(a.source);
  if (a.mask.size() > 4 && a.mask.substr(a.mask.size() - 4) == ".png") inputs.push_back(a.mask);
  refuse_overwrite(a.output, inputs);
  if (a.compare)
    for (BlendMethod m : {BlendMethod::MaskSeam, BlendMethod::FrameSeam, BlendMethod::Classic})
      refuse_overwrite(with_suffix(a.output, to_string(m)), inputs);
  const FaceModel model = a.c.load_model();
  ReplayOptions o;
  o.mask = a.mask;
  o.retime = parse_retime_direction(a.retime);
  o.audio = parse_audio_choice(a.audio);
  o.method = parse_blend_method(a.method);
  o.colour = parse_colour_mode(a.colour);
  if (a.parse != "on" && a.parse != "off") throw Error("--parse " + a.parse, "expected on or off");
  o.parse = a.parse == "on";
  o.membrane = parse_membrane_kind(a.membrane);
  if (a.core_rings < 0) throw Error("--core-rings " + std::to_string(a.core_rings), "must be 0 or more");
  o.core_rings = a.core_rings;
  if (a.crf < 0 || a.crf > 50) throw Error("--crf " + std::to_string(a.crf), "must be 0..50");
  o.crf = a.crf;
  if (a.stream != "on" && a.stream != "off") throw Error("--stream " + a.stream, "expected on or off");
  const bool stream = a.stream == "on";
  if (stream && a.compare) throw Error("--stream on", "cannot be combined with --compare (whole-clip comparators)");
  if (stream && !stream_unsupported(o).empty()) throw Error("--stream on", stream_unsupported(o));
  o.debug_dir = a.debug;
  o.debug_frames = a.debug_frames;
  o.quiet = a.c.quiet;
  o.flicker = a.json || a.compare;  // the figure is reported only there
  // Bad options fail now, not after a minute of tracking.
  if (a.mask.size() > 4 && a.mask.substr(a.mask.size() - 4) == ".png") {
    if (!fs::is_regular_file(a.mask)) throw Error(a.mask, "painted mask file does not exist");
  } else {
    (void)region_mask(model.topology(), a.mask);
  }
  if (!fs::exists(a.source)) throw Error(a.source, "file does not exist");
  // The clips are probed before the (slow) predictor load: a bad file fails at once.
  (void)probe(a.source);
  if (!fs::is_directory(a.target)) (void)probe(a.target);
  auto tt = std::chrono::steady_clock::now();
  TrackedClip target, source;
  {
    const LandmarkDetector detector(a.c.predictor);
    target = load_target(a.target, model, detector, a.c.quiet);
    source = load_source(a.source, model, detector, nullptr, a.c.quiet);
  }
  // replay() needs no landmark detector: dlib's predictor (~95 MB) goes back
  // to the system before it, not after, which lowers replay's peak RSS.
  malloc_trim(0);
  const double track_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - tt).count();
  json out;
  auto one = [&](BlendMethod m, const std::string& path) {
    ReplayOptions oo = o;
    oo.method = m;
    if (!oo.debug_dir.empty() && a.compare) oo.debug_dir = (fs::path(o.debug_dir) / to_string(m)).string();
    ReplayResult r = stream ? stream_replay_file(source, target, path, oo, StreamOptions{}, model)
                            : replay(source, target, path, oo, model);
    r.stage_seconds["track"] = track_s;
    return result_json(r);
  };
  if (a.compare) {
    for (BlendMethod m : {BlendMethod::Seam, BlendMethod::MaskSeam, BlendMethod::FrameSeam, BlendMethod::Classic})
      out[to_string(m)] = one(m, m == BlendMethod::Seam ? a.output : with_suffix(a.output, to_string(m)));
  } else {
    out = one(o.method, a.output);
  }
  out["wall_seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (a.json) std::printf("%s\n", out.dump().c_str());
}

struct PrepareArgs {
  CommonArgs c;
  std::string video, dir;
};

struct AlignArgs {
  CommonArgs c;
  std::string source, target, mask = "face", retime = "source", preview, plot;
  bool json = false, wireframe = false;
};

void run_align(const AlignArgs& a) {
  if (a.preview.empty() && a.plot.empty() && !a.json)
    throw Error("align", "nothing to do: give --preview OUT.mp4, --retime-plot OUT.png or --json");
  std::vector<std::string> inputs = target_inputs(a.target);
  inputs.push_back(a.source);
  refuse_overwrite(a.preview, inputs);
  refuse_overwrite(a.plot, inputs);
  const FaceModel model = a.c.load_model();
  const LandmarkDetector detector(a.c.predictor);
  TrackedClip target = load_target(a.target, model, detector, a.c.quiet);
  TrackedClip source = load_source(a.source, model, detector, nullptr, a.c.quiet);
  source.load_frames();
  target.load_frames();
  const Topology& topo = model.topology();
  RetimeOptions ro;
  ro.direction = parse_retime_direction(a.retime);
  const ClipTiming stime = clip_timing(source), ttime = clip_timing(target);  // each clip's own time
  ro.source_fps = stime.fps;
  ro.target_fps = ttime.fps;
  ro.source_times_s = stime.times_s;
  ro.target_times_s = ttime.times_s;
  const auto sl = lip_sequence(source.track, model), tl = lip_sequence(target.track, model);
  const RetimeMap map = retime(sl, tl, ro);
  if (!a.plot.empty()) {
    const std::vector<float> sy = lower_lip_signal(sl, topo), ty = lower_lip_signal(tl, topo);
    std::vector<uchar> buf;
    cv::imencode(".png", retime_plot(sy, ty, map), buf);
    write_file_atomically(a.plot, std::string(buf.begin(), buf.end()));
  }
  if (!a.preview.empty()) {
    const bool painted = a.mask.size() > 4 && a.mask.substr(a.mask.size() - 4) == ".png";
    if (painted) throw Error(a.mask, "painted masks are previewed by `facebooth replay --debug`, not here");
    const std::vector<uint8_t> mask = region_mask(topo, a.mask);
    AlignOptions ao;
    ao.cover_scale = cover_scale(topo, source.track.neutral_face(model), target.track.neutral_face(model));
    const cv::Size size = target.frames[0].image.size();
    VideoWriterOptions vo;
    const bool to_source = ro.direction == RetimeDirection::TargetToSource;
    const ClipTiming& out_time = to_source ? stime : ttime;
    vo.fps = out_time.fps;
    vo.variable_frame_rate = out_time.variable;
    VideoWriter writer(a.preview, size.width, size.height, vo);
    Progress progress("align " + a.preview, static_cast<int64_t>(map.map.size()), a.c.quiet);
    for (size_t k = 0; k < map.map.size(); ++k) {
      const size_t s = to_source ? k : static_cast<size_t>(map.map[k]);
      const size_t t = to_source ? static_cast<size_t>(map.map[k]) : k;
      cv::Mat frame = target.frames[t].image;
      if (source.track.frames[s].tracked && target.track.frames[t].tracked) {
        const AlignedFrame al = align_frame(topo, source.track.face(model, s), source.track.frames[s].pose,
                                            source.frames[s].image, target.track.frames[t].pose, size, ao);
        frame = preview_frame(frame, al, topo, mask, a.wireframe);
      }
      if (out_time.variable) writer.write(frame, out_time.pts_us[k]);
      else writer.write(frame);
      progress.advance();
    }
    writer.finish(out_time.end_us);
    progress.finish();
  }
  if (a.json) {
    const json j = {{"direction", a.retime}, {"map", map.map}, {"cost", map.cost},
                    {"source_frames", sl.size()}, {"target_frames", tl.size()}};
    std::printf("%s\n", j.dump().c_str());
  }
}

struct EvalArgs {
  CommonArgs c;
  std::string result, target, source, debug, parse = "on";
  int stride = 5;  // a descriptor costs ~0.17 s: a 10 s clip takes ~15 s of them at 5, ~55 s at 1
  bool json = false;
};

// Result frame t is target frame t (retime source→target or off). The source,
// when given, colours the artefact reference, gives the reference descriptor
// and the parse figures' source model, hair map and brows: no source frame
// is matched to a result frame.
void run_eval(const EvalArgs& a) {
  if (a.parse != "on" && a.parse != "off") throw Error("--parse " + a.parse, "expected on or off");
  const FaceModel model = a.c.load_model();
  const LandmarkDetector detector(a.c.predictor);
  TrackedClip target = load_target(a.target, model, detector, a.c.quiet);
  std::optional<TrackedClip> source;
  if (!a.source.empty()) source = load_source(a.source, model, detector, nullptr, a.c.quiet);
  std::optional<FaceDescriptorNet> net;
  std::string no_net;
  if (source && a.stride > 0) {
    try {
      net.emplace();
    } catch (const Error& e) {
      no_net = e.what();
    }
  }
  QualityOptions o;
  o.identity_stride = a.stride;
  o.debug_dir = a.debug;
  o.parse = a.parse == "on";
  const QualityClip t{target.video, &target.track, nullptr, std::nullopt};
  const QualityClip s{source ? source->video : "", source ? &source->track : nullptr, nullptr, std::nullopt};
  QualityReport r = evaluate_result(a.result, t, source ? &s : nullptr, model, net ? &*net : nullptr, o);
  if (!source) r.identity_note = "no --source";
  else if (a.stride <= 0) r.identity_note = "--stride 0";
  else if (!net) r.identity_note = no_net;
  json j = to_json(r);
  j["result"] = a.result;
  if (a.json) {
    std::printf("%s\n", j.dump().c_str());
    return;
  }
  auto f = [](double v) { return std::isfinite(v) ? std::to_string(v).substr(0, 6) : std::string("-"); };
  std::printf("%s: %lld frames, %lld with a face\n", a.result.c_str(), static_cast<long long>(r.frames),
              static_cast<long long>(r.face_frames));
  if (r.identity)
    std::printf("  identity: distance to source %s, to target %s, nearer the source on %s of %lld frames (min margin %s at frame %lld)\n",
                f(r.distance_to_source).c_str(), f(r.distance_to_target).c_str(), f(r.nearer_source_fraction).c_str(),
                static_cast<long long>(r.identity_frames), f(r.min_margin).c_str(),
                static_cast<long long>(r.identity_worst_frame));
  else
    std::printf("  identity: unavailable (%s)\n", r.identity_note.c_str());
  std::printf("  artefacts: %s px a frame (%lld in all%s); uncovered: %s px a frame (%lld in all)\n",
              f(r.artefacts_per_frame).c_str(), static_cast<long long>(r.artefacts_total),
              r.source_colours ? "" : ", against the target's colours only", f(r.uncovered_per_frame).c_str(),
              static_cast<long long>(r.uncovered_total));
  std::printf("  seam visibility %s levels (worst %s at frame %lld); flicker %s; PSNR face %s dB, background %s dB\n",
              f(r.seam_visibility).c_str(), f(r.seam_visibility_max).c_str(), static_cast<long long>(r.seam_worst_frame),
              f(r.flicker).c_str(), f(r.psnr_face).c_str(), f(r.psnr_background).c_str());
  const ParseFigures& p = r.parse;
  if (!p.available) {
    std::printf("  parse figures: unavailable (%s)\n", p.note.c_str());
    return;
  }
  auto n = [](int64_t v) { return static_cast<long long>(v); };
  std::printf("  source hair on the target's skin: mean %s, max %s of the skin (%lld px) at frame %lld; %lld frames over %.2f\n",
              f(p.source_hair.mean).c_str(), f(p.source_hair.worst).c_str(), n(p.source_hair_max_px),
              n(p.source_hair.worst_frame), n(p.source_hair.faulty_frames), ParseFigures::kHairFault);
  if (p.occluder_kept.frames)
    std::printf("  target's glasses and hands kept: mean %s, worse side min %s at frame %lld; %lld of %lld frames under %.2f\n",
                f(p.occluder_kept.mean).c_str(), f(p.occluder_worst_side.worst).c_str(),
                n(p.occluder_worst_side.worst_frame), n(p.occluder_worst_side.faulty_frames), n(p.occluder_kept.frames),
                ParseFigures::kKeptFault);
  else
    std::printf("  target's glasses and hands kept: none in front of the face\n");
  std::printf("  brows missing: presence against the source's (contrast %s) mean %s, min %s at frame %lld; %lld frames under %.2f\n",
              f(p.source_brows).c_str(), f(p.brow_presence.mean).c_str(), f(p.brow_presence.worst).c_str(),
              n(p.brow_presence.worst_frame), n(p.brow_presence.faulty_frames), ParseFigures::kPresenceFault);
  std::printf("  brows doubled: the target's showing mean %s, max %s at frame %lld; %lld frames over %.2f\n",
              f(p.brows_showing.mean).c_str(), f(p.brows_showing.worst).c_str(), n(p.brows_showing.worst_frame),
              n(p.brows_showing.faulty_frames), ParseFigures::kShowingFault);
  std::printf("  specks: %s a frame (%lld in all), max %s at frame %lld; %lld frames with %lld or more\n",
              f(p.specks.mean).c_str(), n(p.specks_total), f(p.specks.worst).c_str(), n(p.specks.worst_frame),
              n(p.specks.faulty_frames), n(ParseFigures::kSpecksFault));
  std::printf("  the target's face through the new one: mean %s, max %s at frame %lld; %lld frames over %.2f\n",
              f(p.target_inside.mean).c_str(), f(p.target_inside.worst).c_str(), n(p.target_inside.worst_frame),
              n(p.target_inside.faulty_frames), ParseFigures::kInsideFault);
  std::printf("  the new skin's cast off both faces' tones (a*b*): mean %s, max %s at frame %lld; %lld frames over %.0f\n",
              f(p.skin_cast.mean).c_str(), f(p.skin_cast.worst).c_str(), n(p.skin_cast.worst_frame),
              n(p.skin_cast.faulty_frames), ParseFigures::kCastFault);
}

}  // namespace

void add_replay_commands(CLI::App& app) {
  {
    auto a = std::make_shared<PrepareArgs>();
    CLI::App* cmd = app.add_subcommand("prepare", "Track a target clip once, so replays into it skip tracking");
    cmd->add_option("VIDEO", a->video, "target video")->required();
    cmd->add_option("-o,--output", a->dir, "folder to write (target.json)")->required();
    add_common(cmd, a->c);
    cmd->callback([a] {
      refuse_overwrite(a->dir, {a->video});  // before the model loads (prepare_target checks again)
      const int64_t frames = probe(a->video).frame_count;  // a bad clip fails before the slow loads
      const FaceModel model = a->c.load_model();
      const LandmarkDetector detector(a->c.predictor);
      Progress progress("prepare " + a->video, frames, a->c.quiet);
      prepare_target(a->video, a->dir, model, detector, &progress);
      progress.finish();
    });
  }
  {
    auto a = std::make_shared<ReplayArgs>();
    CLI::App* cmd = app.add_subcommand("replay", "Replace the target's face with the source's: the whole pipeline");
    cmd->add_option("--source", a->source, "source video (the face to put in)")->required();
    cmd->add_option("--target", a->target, "target video, or a folder from `facebooth prepare`")->required();
    cmd->add_option("-o,--output", a->output, "result (MP4)")->required();
    cmd->add_option("--mask", a->mask, "face | eyes | eyes-nose | mouth | a PNG painted on the first target frame");
    cmd->add_option("--retime", a->retime, "source (source follows the target's timing) | target | off");
    cmd->add_option("--audio", a->audio, "target | source | none");
    cmd->add_option("--method", a->method, "seam (the paper) | mask | frame | classic (comparators)");
    cmd->add_option("--colour", a->colour, "auto (match the source's colour and lighting to the target) | off");
    cmd->add_option("--parse", a->parse,
                    "on (keep the source's hair out and its brows whole; the target's glasses, hands, hair and beard in front) | off");
    cmd->add_option("--membrane", a->membrane,
                    "ratio (the seam's residual corrects brightness ratios: features keep their contrast) | additive "
                    "(the paper's)");
    cmd->add_option("--core-rings", a->core_rings,
                    "mask face: the source also keeps everything this many rings inside the outline (1; 0 = features only, "
                    "for two takes of one person)");
    cmd->add_option("--crf", a->crf, "the result's x264 quality, 0..50 (18; lower is better)");
    cmd->add_option("--stream", a->stream,
                    "off (the whole clip at once, the paper) | on (the daemon's streaming replay: the source "
                    "fed frame by frame, sliding windows; retime source/off, audio target/none, seam/frame)");
    cmd->add_flag("--compare", a->compare, "run all four methods; the others go to OUTPUT.<method>.mp4");
    cmd->add_option("--debug", a->debug, "folder for debug PNGs (seam, aligned source, membrane, retime plot)");
    cmd->add_option("--debug-frames", a->debug_frames,
                    "result frames to draw into --debug, e.g. 20,45 (default: six evenly spaced)")
        ->delimiter(',');
    cmd->add_flag("--json", a->json, "print stage times and metrics as JSON");
    add_common(cmd, a->c);
    cmd->callback([a] { run_replay(*a); });
  }
  {
    auto a = std::make_shared<AlignArgs>();
    CLI::App* cmd = app.add_subcommand("align", "Aligned source over the target, no blending; retime plot and map");
    cmd->add_option("--source", a->source, "source video")->required();
    cmd->add_option("--target", a->target, "target video or prepared folder")->required();
    cmd->add_option("--mask", a->mask, "face | eyes | eyes-nose | mouth");
    cmd->add_option("--retime", a->retime, "source | target | off");
    cmd->add_option("--preview", a->preview, "write the preview video (MP4)");
    cmd->add_flag("--wireframe", a->wireframe, "draw the mesh on the preview");
    cmd->add_option("--retime-plot", a->plot, "write the lower-lip motion before/after retiming (PNG, Fig. 4)");
    cmd->add_flag("--json", a->json, "print the retime map and its cost");
    add_common(cmd, a->c);
    cmd->callback([a] { run_align(*a); });
  }
  {
    auto a = std::make_shared<EvalArgs>();
    CLI::App* cmd = app.add_subcommand(
        "eval",
        "How believable a result is: identity, artefacts, holes, seam visibility, flicker, PSNR; with --source the "
        "parse's faults (source hair, target glasses kept, brows missing or doubled, specks)");
    cmd->add_option("RESULT", a->result, "result video (one frame per target frame)")->required();
    cmd->add_option("--target", a->target, "target video or prepared folder")->required();
    cmd->add_option("--source", a->source, "source video: identity figures and its face colours for the artefacts");
    cmd->add_option("--stride", a->stride,
                    "face descriptor every Nth frame (default 5, ~0.17 s each; 0: no identity figures)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--parse", a->parse,
                    "on (with --source: parse both clips for the source's hair, the target's glasses, the brows, "
                    "specks; 5–14 ms a frame) | off");
    cmd->add_flag("--json", a->json, "one JSON line");
    cmd->add_option("--debug", a->debug,
                    "folder for PNGs of the worst frames (artefacts, holes, seam, background, flicker, and the parse "
                    "figures' with the counted pixels marked)");
    add_common(cmd, a->c);
    cmd->callback([a] { run_eval(*a); });
  }
}

}  // namespace facebooth::cli
