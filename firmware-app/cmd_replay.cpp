// `facebooth prepare`, `replay`, `align` and `eval`: the pipeline of
// pipeline/replay from the command line (the daemon calls the same replay()).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "firmware-app/commands.h"
#include "pipeline/align/align.h"
#include "pipeline/blend/blend.h"
#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/common/progress.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"
#include "pipeline/seam/seam.h"

namespace facebooth::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct ReplayArgs {
  CommonArgs c;
  std::string source, target, output, mask = "face", retime = "source", audio = "target", method = "seam", debug;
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
  const FaceModel model = a.c.load_model();
  const LandmarkDetector detector(a.c.predictor);
  ReplayOptions o;
  o.mask = a.mask;
  o.retime = parse_retime_direction(a.retime);
  o.audio = parse_audio_choice(a.audio);
  o.method = parse_blend_method(a.method);
  o.debug_dir = a.debug;
  o.quiet = a.c.quiet;
  // Bad options fail now, not after a minute of tracking.
  if (a.mask.size() > 4 && a.mask.substr(a.mask.size() - 4) == ".png") {
    if (!fs::is_regular_file(a.mask)) throw Error(a.mask, "painted mask file does not exist");
  } else {
    (void)region_mask(model.topology(), a.mask);
  }
  if (!fs::exists(a.source)) throw Error(a.source, "file does not exist");
  auto tt = std::chrono::steady_clock::now();
  TrackedClip target = load_target(a.target, model, detector, a.c.quiet);
  TrackedClip source = load_source(a.source, model, detector, nullptr, a.c.quiet);
  const double track_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - tt).count();
  json out;
  auto one = [&](BlendMethod m, const std::string& path) {
    ReplayOptions oo = o;
    oo.method = m;
    if (!oo.debug_dir.empty() && a.compare) oo.debug_dir = (fs::path(o.debug_dir) / to_string(m)).string();
    ReplayResult r = replay(source, target, path, oo, model);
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
  const FaceModel model = a.c.load_model();
  const LandmarkDetector detector(a.c.predictor);
  TrackedClip target = load_target(a.target, model, detector, a.c.quiet);
  TrackedClip source = load_source(a.source, model, detector, nullptr, a.c.quiet);
  source.load_frames();
  target.load_frames();
  const Topology& topo = model.topology();
  RetimeOptions ro;
  ro.direction = parse_retime_direction(a.retime);
  ro.source_fps = source.track.fps > 0 ? source.track.fps : 30;
  ro.target_fps = target.track.fps > 0 ? target.track.fps : 30;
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
    vo.fps = to_source ? ro.source_fps : ro.target_fps;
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
      writer.write(frame);
      progress.advance();
    }
    writer.finish();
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
  std::string result, target;
};

void run_eval(const EvalArgs& a) {
  const FaceModel model = a.c.load_model();
  const LandmarkDetector detector(a.c.predictor);
  TrackedClip target = load_target(a.target, model, detector, a.c.quiet);
  target.load_frames();
  VideoReader reader(a.result);
  FlickerMeter flicker;  // streamed: no frame is kept
  double psnr = 0;
  int n = 0;
  Frame f;
  const Topology& topo = model.topology();
  const std::vector<uint8_t> face = region_mask(topo, "face");
  size_t frames = 0;
  for (size_t t = 0; reader.read(f); ++t, ++frames) {
    if (t >= target.frames.size()) throw Error(a.result, "has more frames than the target");
    cv::Mat m = cv::Mat::zeros(f.image.size(), CV_8U);
    if (target.track.frames[t].tracked) {
      m = seam_mask(topo, target.track.vertices_2d(model, t), face, f.image.size());
      psnr += psnr_inside(f.image, target.frames[t].image, m);
      ++n;
    }
    cv::Mat so, st, sm;  // half size, as replay measures it
    cv::resize(f.image, so, f.image.size() / 2, 0, 0, cv::INTER_AREA);
    cv::resize(target.frames[t].image, st, f.image.size() / 2, 0, 0, cv::INTER_AREA);
    cv::resize(m, sm, f.image.size() / 2, 0, 0, cv::INTER_NEAREST);
    flicker.add(st, {so}, sm);
  }
  const json j = {{"result", a.result},
                  {"frames", frames},
                  {"flicker", flicker.flicker()},
                  {"psnr_face_vs_target", n ? std::min(100.0, psnr / n) : 0.0}};
  std::printf("%s\n", j.dump().c_str());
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
      const FaceModel model = a->c.load_model();
      const LandmarkDetector detector(a->c.predictor);
      Progress progress("prepare " + a->video, probe(a->video).frame_count, a->c.quiet);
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
    cmd->add_flag("--compare", a->compare, "run all four methods; the others go to OUTPUT.<method>.mp4");
    cmd->add_option("--debug", a->debug, "folder for debug PNGs (seam, aligned source, membrane, retime plot)");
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
    CLI::App* cmd = app.add_subcommand("eval", "Flicker and PSNR-in-face of a result against its target (JSON)");
    cmd->add_option("RESULT", a->result, "result video")->required();
    cmd->add_option("--target", a->target, "target video or prepared folder")->required();
    add_common(cmd, a->c);
    cmd->callback([a] { run_eval(*a); });
  }
}

}  // namespace facebooth::cli
