// Face parse stage (stages.h): each clip's parse model, made from a few of
// its frames, and what the composite asks of a parse.
#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "pipeline/replay/stages.h"
#include "pipeline/replay/two_threads.h"

namespace facebooth {

namespace {

constexpr int kModelFrames = 8;  // frames a clip's parse model is made from, spread over its tracked ones

ParseModel clip_parse_model(const TrackedClip& clip, const FaceModel& model) {
  const Track& track = clip.track;
  std::vector<size_t> tracked;
  for (size_t t = 0; t < track.frames.size(); ++t)
    if (track.frames[t].tracked) tracked.push_back(t);
  std::vector<size_t> pick;
  const size_t n = std::min<size_t>(kModelFrames, tracked.size());
  for (size_t i = 0; i < n; ++i) pick.push_back(tracked[i * tracked.size() / n]);
  FrameCursor frames(clip.video, track.frames.size());
  std::vector<FaceInput> faces;
  for (size_t t : pick) {
    FaceInput in;
    in.image = frames.at(t).clone();  // the cursor's frame is shared until it moves on
    in.xy = track.vertices_2d(model, t);
    in.landmarks = track.frames[t].landmarks.pt;
    faces.push_back(std::move(in));
  }
  return build_parse_model(faces, &model.topology());
}

}  // namespace

bool is_foreign(FacePart p) {
  return p == FacePart::Hair || p == FacePart::Occluder || p == FacePart::Background;
}

bool stays_in_front(FacePart p) {
  return p == FacePart::Glasses || p == FacePart::Occluder || p == FacePart::Hair;
}

ParseModels build_parse_models(const TrackedClip& source, const TrackedClip& target, const FaceModel& model) {
  ParseModels m;
  on_two_threads([&] { m.source = clip_parse_model(source, model); },
                 [&] { m.target = clip_parse_model(target, model); }, [] {});
  return m;
}

FaceParse parse_aligned_source(const ParseModels& models, const Topology& topology, const AlignedFrame& aligned) {
  FaceInput in;
  in.image = aligned.image;  // the source's own colours (before the gain): its model's
  in.xy = aligned.target_xy;
  in.visible = aligned.visible;
  return parse_face(models.source, &topology, in);
}

FaceParse parse_target(const ParseModels& models, const Topology& topology, const cv::Mat& frame,
                       const AlignedFrame& aligned, const std::array<cv::Point2f, 68>& landmarks) {
  FaceInput in;
  in.image = frame;
  in.xy = aligned.target_xy;
  in.visible = aligned.visible;
  in.landmarks = landmarks;
  return parse_face(models.target, &topology, in);
}

cv::Mat part_mask(const FaceParse& parse, bool (*which)(FacePart)) {
  cv::Mat lut(1, 256, CV_8U);
  for (int i = 0; i < 256; ++i) lut.at<uint8_t>(i) = i < kFacePartCount && which(static_cast<FacePart>(i)) ? 255 : 0;
  cv::Mat out;
  cv::LUT(parse.labels, lut, out);
  return out;
}

int64_t overlay_target_front(cv::Mat& out, const cv::Mat& target, const cv::Mat& region, const FaceParse& parse) {
  cv::Mat front = part_mask(parse, stays_in_front) & region;
  const int64_t n = cv::countNonZero(front);
  if (n == 0) return 0;
  // A pixel's grow and a 3×3 soften: a rim's anti-aliased edge comes back
  // with it, and the new skin meets it without a step.
  cv::dilate(front, front, cv::Mat());
  cv::Mat alpha;
  cv::GaussianBlur(front, alpha, {3, 3}, 0);
  for (int y = 0; y < out.rows; ++y) {
    const uint8_t* a = alpha.ptr<uint8_t>(y);
    const cv::Vec3b* t = target.ptr<cv::Vec3b>(y);
    cv::Vec3b* o = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < out.cols; ++x) {
      if (!a[x]) continue;
      for (int c = 0; c < 3; ++c) o[x][c] = static_cast<uint8_t>((t[x][c] * a[x] + o[x][c] * (255 - a[x]) + 127) / 255);
    }
  }
  return n;
}

}  // namespace facebooth
