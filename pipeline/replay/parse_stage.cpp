// Face parse stage (stages.h): each clip's parse model, made from a few of
// its frames, and what the composite asks of a parse.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "pipeline/replay/stages.h"
#include "pipeline/replay/two_threads.h"

namespace facebooth {

namespace {

constexpr size_t kModelSpan = 90;    // a clip's parse model from kParseModelFrames over its first this many tracked frames (3 s at 30 fps)

ParseModel clip_parse_model(const TrackedClip& clip, const FaceModel& model, const ParseOptions& options) {
  const Track& track = clip.track;
  std::vector<size_t> tracked;
  for (size_t t = 0; t < track.frames.size(); ++t)
    if (track.frames[t].tracked) tracked.push_back(t);
  // Spread over the first kModelSpan tracked frames: decoding the whole clip
  // once more for its model took more than parsing every frame of it.
  const size_t span = std::min(tracked.size(), kModelSpan);
  std::vector<size_t> pick;
  const size_t n = std::min<size_t>(kParseModelFrames, span);
  for (size_t i = 0; i < n; ++i) pick.push_back(tracked[i * span / n]);
  FrameCursor frames(clip.video, track.frames.size());
  std::vector<FaceInput> faces;
  for (size_t t : pick) {
    FaceInput in;
    in.image = frames.at(t).clone();  // the cursor's frame is shared until it moves on
    in.xy = track.vertices_2d(model, t);
    in.landmarks = track.frames[t].landmarks.pt;
    faces.push_back(std::move(in));
  }
  return build_parse_model(faces, &model.topology(), options);
}

}  // namespace

ParseModels build_parse_models(const TrackedClip& source, const TrackedClip& target, const FaceModel& model) {
  ParseModels m;
  // Hair and hands are areas: 32 px an eye distance, a quarter of 64's cost.
  // Only a target with glasses is parsed at 64 (its rims are a few pixels
  // wide): its model is made again at that resolution.
  m.source_options.pixels_per_iod = 32;
  on_two_threads([&] { m.source = clip_parse_model(source, model, m.source_options); },
                 [&] { m.target = target_parse_model(target, model, m.target_options); }, [] {});
  return m;
}

ParseModel target_parse_model(const TrackedClip& target, const FaceModel& model, ParseOptions& options) {
  options.pixels_per_iod = 32;
  ParseModel m = clip_parse_model(target, model, options);
  if (!m.glasses) return m;
  options.pixels_per_iod = 64;
  return clip_parse_model(target, model, options);
}

FaceParse parse_aligned_source(const ParseModels& models, const Topology& topology, const AlignedFrame& aligned) {
  FaceInput in;
  in.image = aligned.image;  // the source's own colours (before the gain): its model's
  in.xy = aligned.target_xy;
  in.visible = aligned.visible;
  return parse_face(models.source, &topology, in, models.source_options);
}

FaceParse parse_target(const ParseModels& models, const Topology& topology, const cv::Mat& frame,
                       const AlignedFrame& aligned, const std::array<cv::Point2f, 68>& landmarks) {
  FaceInput in;
  in.image = frame;
  in.xy = aligned.target_xy;
  in.visible = aligned.visible;
  in.landmarks = landmarks;
  return parse_face(models.target, &topology, in, models.target_options);
}

}  // namespace facebooth
