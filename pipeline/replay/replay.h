// facebooth replay: the whole pipeline, source take → composited target video
// (paper Fig. 2: track, retime, align, seam, blend), shared by the CLI
// (`facebooth replay`, `prepare`, `align`) and the daemon — one path, not two.
// replay() is a chain of stages (stages.h); docs/composite.md says how the
// seam, colour transfer and membrane work together.
//
// Takes: a source (a video file, optionally already tracked — the daemon
//   tracks while recording), a target (a video file, or a folder made by
//   prepare_target(): the target clip's track is then not recomputed), an
//   output path and ReplayOptions; the FaceModel and LandmarkDetector.
// Guarantees:
//   - Output: H.264 MP4 (yuv420p) of the target's size; with retime
//     SourceToTarget/Off one frame per target frame, at the target frame's
//     time, TargetToSource one per source frame at its time: the driving
//     clip's duration and frame timing (a variable frame rate keeps its
//     timestamps, a constant one its rate; ClipTiming), the retime on both
//     clips' real frame times. Audio as asked (target's, source's — for
//     dubbing, cut to the source frames the retime map shows first —, or
//     none). Written to a temporary name and renamed: a failed replay leaves
//     no output and an existing file untouched.
//   - Frames where either face is not tracked are the target frame unchanged.
//   - Method::Seam is the paper (§6: graph cut over vertices × frames with
//     spatial and temporal edges, MVC blending), made to hold on two
//     different people: the aligned source is colour- and light-matched to
//     the target first (ColourMode::Auto); only pixels the aligned source
//     covers (less 2 px) are composited, only vertices with a valid patch take
//     part, less what covers the source's face from outside it (its hair
//     across a forehead corner), which stays the target's; the membrane trusts
//     only seam vertices where both faces show skin, is a brightness ratio by
//     default (MembraneKind) and is smoothed in time on the mesh; the core is
//     the features and everything core_rings rings inside the outline, plus
//     each frame's own brows, eyes, nose and mouth of both faces. A target
//     frame that repeats the one before it gets the same composite
//     (hold_repeated_frames; metrics "held_frames"). MaskSeam, FrameSeam and
//     Classic are comparators: (a) the mask boundary as the seam, (b)
//     per-frame seams without temporal edges, (c) 68-landmark Delaunay warp +
//     cv::seamlessClone.
//   - ReplayResult: per-stage wall times and the eval metrics (seam colour
//     difference, label change rate, temporal flicker when
//     ReplayOptions::flicker, PSNR inside the face when source == target).
//   - Memory does not grow with the clips' length beyond per-vertex samples:
//     each clip is streamed (frame_stream.h: one frame held, a few decoded
//     ahead on a second thread), the seam works on per-vertex colours; the
//     first alignment's pixels are kept for the blend pass up to
//     keep_aligned_bytes, the frames past that aligned again.
//   - debug_dir: PNGs of mask boundary / seam / source region (Fig. 5), the
//     aligned source, the membrane, the colour gains, and the retime plot (Fig. 4).
// Errors: facebooth::Error naming the input ("<source.mp4>: no face found in
//   any frame", "<dir>: not a prepared target (no target.json)", …).
// Cost: dominated by tracking (~10 ms a frame) unless the tracks are given;
//   then align + seam + blend + encode ≈ 10–15 ms a frame at 640×480.
// Threads: replay() runs a decoding thread of its own and a helper for each
//   pass (all joined before it returns, also on an Error) besides the encoder's.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/blend/blend.h"
#include "pipeline/colour/colour.h"
#include "pipeline/common/frame.h"
#include "pipeline/landmarks/landmarks.h"
#include "pipeline/model/model.h"
#include "pipeline/retime/retime.h"
#include "pipeline/track/track.h"

namespace facebooth {

class Progress;

enum class AudioChoice { Target, Source, None };
enum class BlendMethod { Seam, MaskSeam, FrameSeam, Classic };
AudioChoice parse_audio_choice(const std::string& s);      // "target" | "source" | "none"
BlendMethod parse_blend_method(const std::string& s);      // "seam" | "mask" | "frame" | "classic"
RetimeDirection parse_retime_direction(const std::string& s);  // "source" | "target" | "off"
const char* to_string(BlendMethod m);

struct ReplayOptions {
  std::string mask = "face";  // "face" | "eyes" | "eyes-nose" | "mouth" | a PNG painted on the first target frame
  RetimeDirection retime = RetimeDirection::SourceToTarget;
  AudioChoice audio = AudioChoice::Target;
  BlendMethod method = BlendMethod::Seam;
  ColourMode colour = ColourMode::Auto;  // colour and lighting transfer before the seam (colour.h)
  MembraneKind membrane = MembraneKind::Ratio;  // how the seam's residual is spread (blend.h)
  // Mask "face": the core also holds every vertex this many rings inside the
  // outline, above the brows two rings more (1: a different person's face, the
  // seam only in the outer rings and the forehead's outer rows; 0: only the
  // features, the seam free to find where two takes of one person agree — a
  // multi-take montage).
  int core_rings = 1;
  // The report's figures: the temporal flicker (an optical flow a frame pair,
  // on the composited face's crop at ≤ 160 px: FaceFlickerMeter) and the parse's fault figures (metrics
  // source_foreign_composited_px: the source's hair, occluders and background
  // inside the composited region, per frame; target_occluder_kept /
  // _worst_side: the share of the target's rims and occluders the result
  // kept, mean over frames and the worse side's minimum; each with its worst
  // frame) — not needed to make the result, so only when asked for
  // (`replay --json` / `--compare`, tests, benches of quality).
  bool flicker = false;
  // A target frame that repeats the one before it (repeats_frame over the
  // target's face: a lower-rate film padded with repeats) gets the same
  // composite again, so the new face keeps the film's own cadence instead of
  // moving where the film stands still. false = composite every frame anew.
  bool hold_repeated_frames = true;
  // Parse both faces (pipeline/parse): the source's hair, occluders and
  // background never enter the target, at the seam's vertices and pixel by
  // pixel; the target's glasses, hands and hair over the face are put back
  // in front of the new face. false: the occluders from skin colour alone.
  bool parse = true;
  std::string debug_dir;      // empty: no debug PNGs
  std::vector<int> debug_frames;  // output frames drawn into debug_dir; empty: six evenly spaced
  int crf = 18;
  // The first pass's aligned pixels kept for the blend pass (the pixels
  // each frame's alignment drew, as runs: 0.36 MB a 720p frame), up to this
  // many bytes in all; frames past it are aligned and their source frame
  // decoded again. The bound keeps memory independent of the clip's length;
  // a larger one trades memory for that second alignment. 192 MB keeps 527
  // of a 20 s 720p take's 600 frames, within 2.1x the time of a 10 s one and
  // under 600 MB peak on 2 cores.
  size_t keep_aligned_bytes = size_t{192} << 20;
  bool quiet = false;         // no progress lines
  std::function<void(const std::string& stage, double fraction)> on_progress;  // e.g. the daemon's status
};

// A tracked clip: its file, its track, and (once loaded) its frames.
// replay() never needs frames: it streams the file (frame_stream.h), one frame
// held at a time; load_frames() is for callers that want a whole clip in
// memory (`align --preview`, the daemon's quality report by a frame map).
struct TrackedClip {
  std::string video;
  Track track;
  std::vector<Frame> frames;  // decoded; empty until load_frames()
  void load_frames();         // decodes `video` (throws Error on a bad file)
};

// A clip's own timing: its decoded frames' presentation times and
// the file's duration. Variable-frame-rate clips (probe: variable_frame_rate) keep
// their timestamps in every output that follows their frames; constant ones
// are written at their container's rate. Decodes nothing where it can: the
// frames if loaded, else a constant-rate clip's track times (as decoded when
// it was tracked), else one pass over the stream without pixels
// (VideoReader::skip: a variable rate's container times).
struct ClipTiming {
  std::vector<int64_t> pts_us;  // one a frame, as decoded
  std::vector<double> times_s;  // from the first frame
  double fps = 30;              // constant: the container's rate; variable: the average
  bool variable = false;
  int64_t end_us = 0;           // where the last frame ends, on the pts clock
  double duration_s = 0;
};
ClipTiming clip_timing(const TrackedClip& clip);

// Tracks `video` once and writes DIR/target.json (the track, with the video's
// absolute path and size) so replays into it skip tracking, and keeps the clip
// in the folder as DIR/clip.<ext> (prepared_clip_path): a hard link, or a copy
// where none can be made (another file system), so the folder keeps working
// when the original is moved or deleted. Atomic per file; the clip itself is
// never written. Refuses (Error naming both paths, before tracking) a DIR or a
// DIR/target.json that is the same file as `video` (same_file.h).
void prepare_target(const std::string& video, const std::string& dir, const FaceModel& model,
                    const LandmarkDetector& detector, Progress* progress = nullptr);
std::string prepared_clip_path(const std::string& dir, const std::string& original);
// The files a target argument reads, for refuse_overwrite(): a video itself;
// for a prepared folder the folder, its target.json, its copy of the clip and
// the original clip. Cheap: reads target.json, decodes nothing.
std::vector<std::string> target_inputs(const std::string& dir_or_video);
// A prepared folder (checks the model hash; its own copy of the clip, else
// the original path it was prepared from), or a plain video (tracked now).
TrackedClip load_target(const std::string& dir_or_video, const FaceModel& model, const LandmarkDetector& detector,
                        bool quiet = false);
// A source video, tracked now unless `track` is given (the daemon's on-the-fly track).
TrackedClip load_source(const std::string& video, const FaceModel& model, const LandmarkDetector& detector,
                        const Track* track = nullptr, bool quiet = false);

// The retime input of a track: the inner-lip loop (model space) of every frame,
// the last tracked one held over gaps (the neutral face before the first).
std::vector<Eigen::Matrix3Xf> lip_sequence(const Track& track, const FaceModel& model);
// The lower-lip centre's vertical position per frame (the paper's Fig. 4 signal).
std::vector<float> lower_lip_signal(const std::vector<Eigen::Matrix3Xf>& lips, const Topology& topology);

struct ReplayResult {
  std::string output;
  int64_t frames = 0;
  // retime, align, seam, blend, encode, decode (the time the passes waited for
  // frames decoded on the second thread), flicker (when asked for); track is the caller's
  std::map<std::string, double> stage_seconds;
  std::map<std::string, double> metrics;        // seam_colour_difference, label_change_rate, flicker, psnr_face
                                                // kept_aligned_frames / _mb (the first pass's pixels the blend reused)
  RetimeMap retime;
};

ReplayResult replay(TrackedClip& source, TrackedClip& target, const std::string& output,
                    const ReplayOptions& options, const FaceModel& model);

// Streaming replay: the composite made while the source take records. The
// source's tracked frames are pushed one at a time (push(): queued, cheap);
// a thread of its own runs the same stages as replay() on a sliding window:
//   - retime: OnlineRetime (retime.h) on the same lip-velocity signal, its
//     path committed `retime_horizon` base samples behind the newest frame;
//   - the align pass (VertexSampler) for each output frame as soon as its
//     source frame is final;
//   - occluders held over ±3 frames, colour gains smoothed in time over the
//     frames known so far (σ as replay(): the kernel cut at the newest);
//   - the seam: SlidingSeam (seam.h), `seam_window` frames cut together with
//     the last fixed frame's labels held (the temporal edges reach back into
//     the fixed part), `seam_step` fixed a cut;
//   - each fixed frame's membrane smoothed in time over the frames labelled
//     so far (fixed before it, the latest cut's after it), colour-matched,
//     blended (FrameCompositor) and encoded (OutputWriter) at once.
//   At the take's end (finish()) only the frames of the last window remain:
//   they are cut, composited on two threads and the file is finished.
// Differences from replay() (measured by bench_quality --stream, see
// docs/composite.md): the retime's base rate takes the source's nominal fps,
// the source's parse model is made from its first `parse_span` tracked frames
// (replay(): 90), the source's identity is the tracker's when the first pair
// is sampled, λ is each window's own ratio, and the in-time smoothings see
// only the frames already known. A take no longer than both windows gives
// replay()'s retime and seam.
// Supports what the daemon takes: retime source->target or off (the output
// follows the target's frames), audio from the target or none, methods seam,
// and frame (stream_unsupported() says why not); else use replay().
// Memory: the window's frames (source frames from the newest final retime
// pair on, target frames and samples from the oldest unwritten output frame
// on), independent of the take's length. Threads: one worker (plus a helper
// in the final flush), all joined by finish() or the destructor; the
// destructor without finish() leaves no output.
struct StreamOptions {
  int retime_horizon = 10;  // base samples (≈ frames) the retime's committed path trails the newest source frame
  int seam_window = 20;     // frames a seam cut holds
  int seam_step = 5;        // frames a cut fixes
  // Frames sampled past a frame before its seam inputs are made (its gains'
  // smoothing and its occluders' majority see this far ahead).
  int colour_lookahead = 10;
  int parse_span = 30;      // the source's parse model from 8 of its first this many tracked frames
};
// Why `options` cannot stream ("" = it can).
std::string stream_unsupported(const ReplayOptions& options);

class StreamingReplay {
 public:
  // target: prepared (its track given); source_video: the take's file (its
  // name in messages; the output's audio never comes from it); source_fps:
  // the camera's rate. Quick: checks the options (Error, before any thread
  // starts, for what stream_unsupported() names) and starts the worker,
  // which makes the stages and the target's parse model before the frames.
  StreamingReplay(const TrackedClip& target, std::string source_video, double source_fps, const std::string& output,
                  const ReplayOptions& options, const StreamOptions& stream, const FaceModel& model);
  ~StreamingReplay();
  StreamingReplay(const StreamingReplay&) = delete;
  StreamingReplay& operator=(const StreamingReplay&) = delete;
  // The next source frame (in order, from any one thread; frame k of the
  // take is at k / source_fps): its pixels (kept, not copied), its tracked
  // state and the tracker's identity then (OnlineTracker::identity() and
  // identity_offsets(); the first frame's weights must be given).
  void push(const Frame& frame, const FaceState& state, const Eigen::VectorXf& identity,
            const Eigen::Matrix3Xf& identity_offsets = {});
  // No more frames: the rest composited and the output renamed into place.
  // Rethrows the worker's Error (no output then).
  ReplayResult finish();
  // Frames written so far (for a progress line); source frames pushed and not yet taken in.
  int64_t written() const;
  size_t queued() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A tracked source file streamed through StreamingReplay frame by frame, as
// a take would be (its track's states and identity): `replay --stream on`,
// and the streaming-against-whole-clip figures.
ReplayResult stream_replay_file(const TrackedClip& source, const TrackedClip& target, const std::string& output,
                                const ReplayOptions& options, const StreamOptions& stream, const FaceModel& model);

}  // namespace facebooth
