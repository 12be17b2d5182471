// The whole pipeline (replay.h), as the paper's Fig. 2: one stage after
// another (stages.h), plain values between them.
#include <chrono>
#include <optional>

#include "pipeline/common/error.h"
#include "pipeline/replay/replay.h"
#include "pipeline/replay/stages.h"

namespace facebooth {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

ReplayResult replay(TrackedClip& source, TrackedClip& target, const std::string& output, const ReplayOptions& o,
                    const FaceModel& model) {
  auto stage = [&](const std::string& name, double fraction) {
    if (o.on_progress) o.on_progress(name, fraction);
  };
  if (source.track.tracked_count() == 0) throw Error(source.video, "no face found in any frame");
  if (target.track.tracked_count() == 0) throw Error(target.video, "no face found in any frame");
  ReplayResult result;
  result.output = output;
  ClipStreams clips(source, target);
  const bool seam_method = o.method != BlendMethod::Classic;  // the classic swap needs no seam

  // Retime (Eq. 6): the output's frame pairs.
  Clock::time_point t0 = Clock::now();
  stage("retime", 0);
  const RetimedPairs pairs = retime_clips(source, target, o.retime, model);
  result.retime = pairs.retime;
  const cv::Size size = clips.output_size();
  result.stage_seconds["retime"] = seconds_since(t0);
  const size_t T = pairs.pairs.size();
  std::vector<uint8_t> tracked(T), sampled(T);
  for (size_t k = 0; k < T; ++k) {
    tracked[k] = both_tracked(source, target, pairs.pairs[k]);
    sampled[k] = tracked[k] && seam_method;
  }

  // Face region (§5): the mask on the mesh and its core.
  const FaceRegion region = face_region(o, model, target, size);

  // Face parse: each clip's colours, hair, glasses, hands.
  // Parsed for the composite (parse) or for its fault figures (flicker: the report's figures asked for).
  std::optional<ParseModels> parse;
  if ((o.parse || o.flicker) && seam_method) parse = build_parse_models(source, target, model);
  const ParseModels* parsed = parse ? &*parse : nullptr;

  // Align pass (Eq. 5): every pair aligned and sampled at the vertices.
  const PairAligner aligner(source, target, model, size);
  const VertexSampler sampler(source, target, model, region, aligner, o.colour, o.parse ? parsed : nullptr);
  VertexSamples samples = sample_vertices(sampler, pairs, clips.source, clips.target, sampled, o.keep_aligned_bytes,
                                          [&](double f) { stage("align", f); });

  // Colour and occluders in time, then the seam (§6, Eq. 7–8).
  const SeamProblem problem = colour_in_time(samples, region, model, o.colour, o.method != BlendMethod::FrameSeam);
  t0 = Clock::now();
  const SeamLabels labels = cut_seam(problem, o.method);
  result.stage_seconds["seam"] = seconds_since(t0);
  stage("seam", 1);

  // Membrane (§6) at the vertices of every frame, smoothed in time.
  const Membranes membrane =
      seam_method ? membranes(problem, labels, samples, model.topology(), tracked, membrane_options(o.membrane, o.colour))
                  : Membranes{{}};
  if (seam_method) {
    result.metrics["seam_colour_difference"] = seam_colour_difference(problem, labels);
    result.metrics["label_change_rate"] = label_change_rate(problem, labels);
    result.metrics["lambda"] = labels.lambda;
  }

  // Blend pass (§6) and encode, in output order.
  const VideoWriterOptions video = output_options(o, pairs, source, target);
  const ReplayDebug debug(o.debug_dir, o.debug_frames, T);
  debug.retime(pairs);
  const FrameCompositor compositor(source, target, model, o, pairs, aligner, region, problem, labels, samples,
                                   membrane, debug, parsed);
  OutputWriter out(output, size, video, source, target, o, pairs, tracked);
  const double blend_wait = blend_pass(compositor, out, pairs, clips.source, clips.target);
  out.finish(result);

  result.stage_seconds["align"] = samples.align_seconds + out.align_seconds;
  result.stage_seconds["decode"] = clips.decode_wait_seconds + samples.decode_wait_seconds + blend_wait;
  result.metrics["cover_scale"] = aligner.cover_scale();
  if (seam_method) {  // how much of the first pass's alignment the blend pass reused (keep_aligned_bytes)
    result.metrics["kept_aligned_frames"] = static_cast<double>(samples.kept_frames);
    result.metrics["kept_aligned_mb"] = static_cast<double>(samples.kept_bytes) / (1 << 20);
  }
  return result;
}

}  // namespace facebooth
