// Tracked clips: prepared targets and sources (replay.h).
#include <cmath>
#include <filesystem>

#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/common/same_file.h"
#include "pipeline/common/progress.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"

namespace facebooth {

namespace fs = std::filesystem;

AudioChoice parse_audio_choice(const std::string& s) {
  if (s == "target") return AudioChoice::Target;
  if (s == "source") return AudioChoice::Source;
  if (s == "none") return AudioChoice::None;
  throw Error("audio \"" + s + "\"", "expected target, source or none");
}

BlendMethod parse_blend_method(const std::string& s) {
  if (s == "seam") return BlendMethod::Seam;
  if (s == "mask") return BlendMethod::MaskSeam;
  if (s == "frame") return BlendMethod::FrameSeam;
  if (s == "classic") return BlendMethod::Classic;
  throw Error("method \"" + s + "\"", "expected seam, mask, frame or classic");
}

RetimeDirection parse_retime_direction(const std::string& s) {
  if (s == "source") return RetimeDirection::SourceToTarget;
  if (s == "target") return RetimeDirection::TargetToSource;
  if (s == "off") return RetimeDirection::Off;
  throw Error("retime \"" + s + "\"", "expected source, target or off");
}

const char* to_string(BlendMethod m) {
  switch (m) {
    case BlendMethod::Seam: return "seam";
    case BlendMethod::MaskSeam: return "mask";
    case BlendMethod::FrameSeam: return "frame";
    case BlendMethod::Classic: return "classic";
  }
  return "?";
}

void TrackedClip::load_frames() {
  if (!frames.empty()) return;
  VideoReader reader(video);
  Frame f;
  while (reader.read(f)) frames.push_back(f);
  if (frames.empty()) throw Error(video, "no frames");
  if (!track.frames.empty() && track.frames.size() != frames.size())
    throw Error(video, "has " + std::to_string(frames.size()) + " frames but its track has " +
                           std::to_string(track.frames.size()));
}

ClipTiming clip_timing(const TrackedClip& clip) {
  const VideoInfo info = probe(clip.video);
  ClipTiming c;
  const std::vector<int64_t>& tp = clip.track.pts_us;
  // The track's own times stand in for a pass over the stream only when the
  // container's frame count agrees with the track's; otherwise the pass below
  // counts the frames, and a track that does not fit its clip is refused.
  bool track_times = !info.variable_frame_rate && !tp.empty() && tp.size() == clip.track.frames.size() &&
                     info.frame_count == static_cast<int64_t>(clip.track.frames.size());
  for (size_t k = 1; track_times && k < tp.size(); ++k) track_times = tp[k] > tp[k - 1];
  if (!clip.frames.empty()) {
    for (const Frame& f : clip.frames) c.pts_us.push_back(f.pts_us);
  } else if (track_times) {
    c.pts_us = tp;  // the times it was tracked at: the same decoder's, no decoding
  } else {          // a variable rate's (or an older track's): one pass over the stream, no pixels
    VideoReader reader(clip.video);
    int64_t pts = 0;
    while (reader.skip(pts)) c.pts_us.push_back(pts);
    if (c.pts_us.empty()) throw Error(clip.video, "no frames");
    if (!clip.track.frames.empty() && clip.track.frames.size() != c.pts_us.size())
      throw Error(clip.video, "has " + std::to_string(c.pts_us.size()) + " frames but its track has " +
                                  std::to_string(clip.track.frames.size()));
  }
  for (const int64_t p : c.pts_us) c.times_s.push_back(static_cast<double>(p - c.pts_us.front()) * 1e-6);
  // Constant or variable as the container says (probe); a constant rate's
  // frame k is at exactly k / fps.
  c.variable = info.variable_frame_rate;
  c.fps = info.fps > 0 ? info.fps : 30;
  if (!c.variable)
    for (size_t k = 0; k < c.times_s.size(); ++k) c.times_s[k] = static_cast<double>(k) / c.fps;
  const double span = static_cast<double>(c.pts_us.back() - c.pts_us.front()) * 1e-6;
  c.duration_s = info.duration_s > span ? info.duration_s : span + 1.0 / c.fps;
  c.end_us = c.pts_us.front() + static_cast<int64_t>(std::llround(c.duration_s * 1e6));
  return c;
}

namespace {
TrackedClip track_now(const std::string& video, const FaceModel& model, const LandmarkDetector& detector, bool quiet) {
  TrackedClip clip;
  clip.video = video;
  const VideoInfo info = probe(video);
  Progress progress("track " + video, info.frame_count, quiet);
  clip.track = track_video(video, model, detector, {}, {}, &progress);  // frames not kept: replay streams them
  progress.finish();
  if (clip.track.tracked_count() == 0) throw Error(video, "no face found in any frame");
  return clip;
}
}  // namespace

std::string prepared_clip_path(const std::string& dir, const std::string& original) {
  return (fs::path(dir) / ("clip" + fs::path(original).extension().string())).string();
}

namespace {

// The folder's own copy of the clip: a hard link (no space, no time), or a
// copy where a hard link cannot be made (another file system, no permission).
// Written under a temporary name and renamed, so a re-prepare never leaves a
// half copy; the clip itself is never touched.
void keep_clip(const std::string& video, const std::string& copy) {
  if (same_file(video, copy)) return;  // prepared from the folder's own copy: it is there already
  AtomicFile tmp(copy);
  std::error_code ec;
  fs::create_hard_link(video, tmp.temp_path(), ec);
  if (ec) {
    std::error_code ec2;
    fs::copy_file(video, tmp.temp_path(), ec2);
    if (ec2)
      throw Error(copy, "cannot keep a copy of " + video + " in the prepared folder (hard link: " + ec.message() +
                            "; copy: " + ec2.message() + ")");
  }
  tmp.commit();
}

}  // namespace

std::vector<std::string> target_inputs(const std::string& dir_or_video) {
  if (!fs::is_directory(dir_or_video)) return {dir_or_video};
  const fs::path json = fs::path(dir_or_video) / "target.json";
  std::vector<std::string> out{dir_or_video, json.string()};
  if (!fs::exists(json)) return out;  // load_target() says what is wrong
  const Track t = Track::load(json.string());
  out.push_back(prepared_clip_path(dir_or_video, t.video));
  out.push_back(t.video);
  return out;
}

void prepare_target(const std::string& video, const std::string& dir, const FaceModel& model,
                    const LandmarkDetector& detector, Progress* progress) {
  const std::string json = (fs::path(dir) / "target.json").string();
  const std::string copy = prepared_clip_path(dir, video);
  // Nothing prepare writes may be the clip it reads (its own copy excepted:
  // that is the clip, kept).
  refuse_overwrite(dir, {video});
  refuse_overwrite(json, {video});
  (void)probe(video);  // a bad file fails now, with its own one-line error
  Track track = track_video(video, model, detector, {}, {}, progress);
  if (track.tracked_count() == 0) throw Error(video, "no face found in any frame");
  track.video = fs::absolute(video).lexically_normal().string();
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw Error(dir, "cannot create the folder (" + ec.message() + ")");
  keep_clip(video, copy);  // before target.json: a track never points at a clip the folder lacks
  track.save(json);
}

TrackedClip load_target(const std::string& dir_or_video, const FaceModel& model, const LandmarkDetector& detector,
                        bool quiet) {
  if (fs::is_directory(dir_or_video)) {
    const fs::path json = fs::path(dir_or_video) / "target.json";
    if (!fs::exists(json)) throw Error(dir_or_video, "not a prepared target (no target.json; run facebooth prepare)");
    TrackedClip clip;
    clip.track = Track::load(json.string(), &model);
    // The folder's own copy first: the original may have been moved or
    // deleted since (folders prepared before the copy existed use the original).
    const std::string copy = prepared_clip_path(dir_or_video, clip.track.video);
    clip.video = fs::exists(copy) ? copy : clip.track.video;
    if (!fs::exists(clip.video))
      throw Error(json.string(), "its clip is missing: neither " + copy + " nor the original " + clip.track.video +
                                     " exists (prepare the target again)");
    return clip;
  }
  return track_now(dir_or_video, model, detector, quiet);
}

TrackedClip load_source(const std::string& video, const FaceModel& model, const LandmarkDetector& detector,
                        const Track* track, bool quiet) {
  if (!track) return track_now(video, model, detector, quiet);
  if (track->model_hash != model.hash())
    throw Error(video, "its track was made with model " + track->model_hash + ", not " + model.hash());
  if (track->tracked_count() == 0) throw Error(video, "no face found in any frame");
  TrackedClip clip;
  clip.video = video;
  clip.track = *track;
  return clip;
}

}  // namespace facebooth
