// `facebooth track VIDEO -o TRACK [--keyframes FILE] [--json] [--overlay OUT.mp4]`:
// the offline tracker (pipeline/track) over a video file, with progress.
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "firmware-app/commands.h"
#include "pipeline/common/error.h"
#include "pipeline/common/progress.h"
#include "pipeline/common/same_file.h"
#include "pipeline/media/media.h"
#include "pipeline/track/track.h"

namespace facebooth::cli {

namespace {

struct TrackArgs {
  CommonArgs c;
  std::string video, output, keyframes, overlay;
  bool json = false;
};

void run(const TrackArgs& a) {
  if (a.output.empty() && a.overlay.empty() && !a.json)
    throw Error("track", "nothing to do: give -o TRACK, --overlay OUT.mp4 or --json");
  refuse_overwrite(a.output, {a.video, a.keyframes});
  refuse_overwrite(a.overlay, {a.video, a.keyframes, a.output});
  // Inputs are checked before the (slow) model and predictor loads.
  const std::vector<Keyframe> keys = a.keyframes.empty() ? std::vector<Keyframe>{} : load_keyframes(a.keyframes);
  const VideoInfo info = probe(a.video);
  for (const Keyframe& k : keys) {
    const std::string at = "key frame " + std::to_string(k.frame);
    if (k.frame >= info.frame_count)
      throw Error(a.keyframes, at + " is past the video's end (" + a.video + " has " +
                                   std::to_string(info.frame_count) + " frames)");
    for (const cv::Point2f& p : k.landmarks)
      if (p.x < -info.width || p.x > 2.0 * info.width || p.y < -info.height || p.y > 2.0 * info.height)
        throw Error(a.keyframes, at + ": a landmark at (" + std::to_string(p.x) + ", " + std::to_string(p.y) +
                                     ") is far outside the " + std::to_string(info.width) + "x" +
                                     std::to_string(info.height) + " frame");
  }
  const FaceModel model = a.c.load_model();
  const LandmarkDetector detector(a.c.predictor);
  std::vector<Frame> frames;
  Track track;
  {
    Progress progress("track " + a.video, info.frame_count, a.c.quiet);
    track = track_video(a.video, model, detector, {}, keys, &progress, a.overlay.empty() ? nullptr : &frames);
    progress.finish();
  }
  if (!a.output.empty()) track.save(a.output);
  // The clip's own timing (a variable rate's timestamps kept).
  if (!a.overlay.empty()) {
    Progress progress("overlay " + a.overlay, static_cast<int64_t>(frames.size()), a.c.quiet);
    VideoWriterOptions vo;
    vo.fps = info.fps > 0 ? info.fps : 30;  // a variable rate's average
    vo.variable_frame_rate = info.variable_frame_rate;
    VideoWriter writer(a.overlay, track.width & ~1, track.height & ~1, vo);
    for (size_t t = 0; t < frames.size(); ++t) {
      const cv::Mat o = draw_track_overlay(frames[t].image, model, track, t)(cv::Rect(0, 0, track.width & ~1, track.height & ~1));
      if (info.variable_frame_rate) writer.write(o, frames[t].pts_us);
      else writer.write(o);
      progress.advance();
    }
    writer.finish(frames.front().pts_us + static_cast<int64_t>(std::llround(info.duration_s * 1e6)));
    progress.finish();
  }
  if (a.json) {
    const nlohmann::json j = {{"frames", track.frames.size()},
                              {"tracked", track.tracked_count()},
                              {"mean_confidence", track.mean_confidence()},
                              {"landmark_error_iod", track.mean_landmark_error_iod()},
                              // The clip's own timing: a variable rate's average.
                              {"fps", info.fps},
                              {"variable_frame_rate", info.variable_frame_rate},
                              {"duration_s", info.duration_s},
                              {"model_hash", track.model_hash}};
    std::printf("%s\n", j.dump().c_str());
  }
}

}  // namespace

void add_track_command(CLI::App& app) {
  auto args = std::make_shared<TrackArgs>();
  CLI::App* cmd = app.add_subcommand("track", "Track the face in a video: pose, expression, viseme, identity per frame");
  cmd->add_option("VIDEO", args->video, "video file")->required();
  cmd->add_option("-o,--output", args->output, "track file to write (JSON, carries the model's hash)");
  cmd->add_option("--keyframes", args->keyframes, "JSON of user-corrected landmarks for some frames");
  cmd->add_option("--overlay", args->overlay, "write the video with mesh and landmarks drawn on it (MP4)");
  cmd->add_flag("--json", args->json, "print a summary: frames, tracked, mean_confidence, landmark_error_iod");
  add_common(cmd, args->c);
  cmd->callback([args] { run(*args); });
}

}  // namespace facebooth::cli
