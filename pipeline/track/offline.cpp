// Offline tracking: the on-the-fly pass, then identity over the whole
// sequence, key frames and a forward–backward refinement (track.h).
#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <thread>

#include "pipeline/common/error.h"
#include "pipeline/common/progress.h"
#include "pipeline/media/media.h"
#include "pipeline/track/track_internal.h"

namespace facebooth {

using namespace track_detail;

// track_video tracks the two halves of a video on two threads when each has at least this many frames.
constexpr int64_t kMinHalfFrames = 30;

namespace {

// Zero-lag smoothing of one tracked run: One-Euro forward, then backward over
// the result. gap_s[t]: seconds from frame t-1 to frame t (the clip's own
// timing: a variable-rate clip's longer gaps let the filter follow further).
void smooth_run(std::vector<FitResult>& fits, size_t begin, size_t end, const TrackOptions& o,
                const std::vector<double>& gap_s, const std::vector<double>& face_px) {
  for (int pass = 0; pass < 2; ++pass) {
    StateFilter f(o);
    for (size_t k = 0; k < end - begin; ++k) {
      const size_t t = pass == 0 ? begin + k : end - 1 - k;
      const double dt = pass == 0 ? gap_s[t] : gap_s[std::min(t + 1, gap_s.size() - 1)];
      f.apply(fits[t], dt, face_px[t]);
    }
  }
}

}  // namespace

namespace {

// Key frames by frame index.
std::map<int, const Keyframe*> key_map(const std::vector<Keyframe>& keyframes) {
  std::map<int, const Keyframe*> keys;
  for (const Keyframe& k : keyframes) keys[k.frame] = &k;
  return keys;
}

// The on-the-fly pass over frames that `next` hands over one at a time, in
// order, keeping every frame's markers: only this pass sees pixels, so no
// frame is held after it is tracked. `first`: the index of the first frame
// handed over (key frames are looked up by index in the whole video).
struct OnlinePass {
  Track track;
  std::vector<FrameMarkers> markers;
};
OnlinePass online_pass(const std::function<bool(Frame&)>& next, const FaceModel& model, const LandmarkDetector& detector,
                       const TrackOptions& options, const std::map<int, const Keyframe*>& keys, size_t first,
                       Progress* progress) {
  OnlineTracker online(model, detector.clone(), options);
  online.keep_markers(true);
  Frame f;
  for (size_t t = first; next(f); ++t) {
    const auto it = keys.find(static_cast<int>(t));
    online.push(f, it != keys.end() ? &it->second->landmarks : nullptr);
    if (progress) progress->advance();
  }
  return {online.track(), online.markers()};
}

// Steps 2–4 of the offline tracker (identity over the whole sequence, refits,
// key frames, zero-lag smoothing) on the on-the-fly pass's result.
Track finish_offline(OnlinePass pass, double fps, const FaceModel& model, const TrackOptions& options,
                     const std::vector<Keyframe>& keyframes) {
  const std::map<int, const Keyframe*> keys = key_map(keyframes);
  const size_t T = pass.track.frames.size();
  for (const Keyframe& k : keyframes) {
    if (k.frame < 0 || static_cast<size_t>(k.frame) >= T)
      throw Error("keyframes", "frame " + std::to_string(k.frame) + " is outside the video (0.." +
                                   std::to_string(static_cast<int64_t>(T) - 1) + ")");
  }
  Track track = std::move(pass.track);
  if (fps > 0) track.fps = fps;
  std::vector<FrameMarkers> markers = std::move(pass.markers);
  const JawContour contour(model);
  std::vector<double> iod(T, 1.0);
  std::vector<char> tracked(T, 0);
  std::vector<FitResult> fits(T);
  for (size_t t = 0; t < T; ++t) {
    const FaceState& s = track.frames[t];
    tracked[t] = s.tracked;
    iod[t] = inter_ocular(s.landmarks);
    fits[t].pose = s.pose;
    fits[t].expr = s.expr;
    fits[t].vis = s.vis;
  }
  // 2. Identity from frames spread over the whole sequence (confident ones first).
  std::vector<size_t> good;
  for (size_t t = 0; t < T; ++t)
    if (tracked[t] && (track.frames[t].landmark_error_iod <= kIdentitySampleIod || track.frames[t].keyframe))
      good.push_back(t);
  const size_t want = static_cast<size_t>(std::max(1, 2 * options.identity_frames));
  std::vector<size_t> picks;
  for (size_t i = 0; i < std::min(want, good.size()); ++i) picks.push_back(good[i * good.size() / std::min(want, good.size())]);
  Identity identity{track.identity, track.identity_offsets};
  TrackOptions free_fit = options;
  free_fit.expression_prior = 0;
  {
    std::vector<IdentitySample> samples;
    for (size_t t : picks) samples.push_back({markers[t], fits[t], iod[t]});
    refine_identity(model, samples, identity, options, &contour);
  }
  // 3. Forward and backward refits with that identity; key frames pinned.
  std::vector<FitResult> fwd(T), bwd(T);
  std::vector<char> fwd_ok(T, 0), bwd_ok(T, 0);
  for (int dir = 0; dir < 2; ++dir) {
    std::vector<FitResult>& out = dir == 0 ? fwd : bwd;
    std::vector<char>& ok = dir == 0 ? fwd_ok : bwd_ok;
    const FitResult* prev = nullptr;
    for (size_t k = 0; k < T; ++k) {
      const size_t t = dir == 0 ? k : T - 1 - k;
      if (!tracked[t]) {
        if (prev) out[t] = *prev, ok[t] = 2;  // held across a gap (used only between key frames)
        continue;
      }
      const bool key = track.frames[t].keyframe;
      const FitResult warm = prev ? *prev : fits[t];
      out[t] = fit_frame(model, identity, markers[t], kNumLandmarks, &warm, &contour, key || !prev ? free_fit : options,
                         iod[t], key ? 4 : 2);
      ok[t] = 1;
      prev = &out[t];
    }
  }
  std::vector<int> key_frames;
  for (const auto& [f, k] : keys) key_frames.push_back(f);
  for (size_t t = 0; t < T; ++t) {
    const auto next = std::upper_bound(key_frames.begin(), key_frames.end(), static_cast<int>(t));
    const bool bracketed = next != key_frames.end() && next != key_frames.begin() && *(next - 1) < static_cast<int>(t);
    double alpha = 0.5;  // no key frames around: the mean of both directions
    if (bracketed) {
      const int a = *(next - 1), b = *next;
      alpha = static_cast<double>(static_cast<int>(t) - a) / (b - a);
    }
    if (tracked[t]) {
      fits[t] = blend(fwd[t], bwd[t], alpha);
    } else if (bracketed && fwd_ok[t] && bwd_ok[t]) {
      fits[t] = blend(fwd[t], bwd[t], alpha);  // a lost stretch between key frames: interpolated
      tracked[t] = 1;
      track.frames[t].tracked = true;
      track.frames[t].confidence = 0.25f;
    }
  }
  // 4. Refine over the whole sequence: zero-lag smoothing of each tracked run.
  // Per-frame intervals from the presentation times (1/fps where they are
  // missing or not increasing).
  const double dt = track.fps > 0 ? 1.0 / track.fps : 1.0 / 30.0;
  std::vector<double> gap_s(T, dt);
  for (size_t t = 1; t < T; ++t)
    if (track.pts_us[t] > track.pts_us[t - 1]) gap_s[t] = static_cast<double>(track.pts_us[t] - track.pts_us[t - 1]) * 1e-6;
  std::vector<double> face_px(T);
  for (size_t t = 0; t < T; ++t) face_px[t] = 2.5 * iod[t];
  if (options.filter) {
    for (size_t t = 0; t < T;) {
      if (!tracked[t]) { ++t; continue; }
      size_t e = t;
      while (e < T && tracked[e]) ++e;
      smooth_run(fits, t, e, options, gap_s, face_px);
      t = e;
    }
  }
  track.identity = identity.w;
  track.identity_offsets = identity.offsets;
  for (size_t t = 0; t < T; ++t) {
    FaceState& s = track.frames[t];
    if (!tracked[t]) continue;
    if (s.keyframe) fits[t] = fwd[t];  // pinned exactly
    s.pose = fits[t].pose;
    s.expr = fits[t].expr;
    s.vis = fits[t].vis;
    if (markers[t].vertices.size() >= kNumLandmarks) {
      s.landmark_error_iod = landmark_error_iod(model, identity, fits[t], markers[t], iod[t]);
      s.confidence = confidence_from_error(s.landmark_error_iod * 1.25);  // mean → RMS-like scale
    }
  }
  return track;
}

// The offline tracker over frames handed over in order by `next`.
Track track_stream(const std::function<bool(Frame&)>& next, double fps, const FaceModel& model,
                   const LandmarkDetector& detector, const TrackOptions& options,
                   const std::vector<Keyframe>& keyframes, Progress* progress) {
  const std::map<int, const Keyframe*> keys = key_map(keyframes);
  return finish_offline(online_pass(next, model, detector, options, keys, 0, progress), fps, model, options, keyframes);
}

// Two on-the-fly passes joined: the earlier's frames then the later's (its own
// tracker: it starts by detecting the face, as after a lost frame). The first
// pass's identity starts the whole sequence's re-estimate.
OnlinePass join(OnlinePass a, OnlinePass b) {
  if (b.track.frames.empty()) return a;
  a.track.frames.insert(a.track.frames.end(), b.track.frames.begin(), b.track.frames.end());
  a.track.pts_us.insert(a.track.pts_us.end(), b.track.pts_us.begin(), b.track.pts_us.end());
  a.markers.insert(a.markers.end(), std::make_move_iterator(b.markers.begin()), std::make_move_iterator(b.markers.end()));
  return a;
}

}  // namespace

Track track_frames(const std::vector<Frame>& frames, double fps, const FaceModel& model,
                   const LandmarkDetector& detector, const TrackOptions& options,
                   const std::vector<Keyframe>& keyframes, Progress* progress) {
  for (const Keyframe& k : keyframes)  // before any tracking: the count is known
    if (k.frame < 0 || static_cast<size_t>(k.frame) >= frames.size())
      throw Error("keyframes", "frame " + std::to_string(k.frame) + " is outside the video (0.." +
                                   std::to_string(static_cast<int64_t>(frames.size()) - 1) + ")");
  size_t i = 0;
  const auto next = [&](Frame& f) {
    if (i >= frames.size()) return false;
    f = frames[i++];
    return true;
  };
  return track_stream(next, fps, model, detector, options, keyframes, progress);
}

Track track_video(const std::string& video, const FaceModel& model, const LandmarkDetector& detector,
                  const TrackOptions& options, const std::vector<Keyframe>& keyframes, Progress* progress,
                  std::vector<Frame>* frames_out) {
  VideoReader reader(video);
  const VideoInfo info = reader.info();
  if (progress) progress->set_total(info.frame_count);
  // Decoded and tracked one frame at a time; kept only when asked for.
  Frame first;
  if (!reader.read(first)) throw Error(video, "no frames");
  bool first_given = false;
  const auto next = [&](Frame& f) {
    if (!first_given) {
      f = first;
      first = Frame{};
      first_given = true;
    } else if (!reader.read(f)) {
      return false;
    }
    if (frames_out) frames_out->push_back(f);
    return true;
  };
  if (frames_out) frames_out->clear();
  const std::map<int, const Keyframe*> keys = key_map(keyframes);
  // Both cores: the second half is tracked at the same time by a
  // tracker of its own, on a second reader that steps over the first half
  // (decoded, not converted). The halves' trackers are independent; the
  // identity, the refits and the smoothing below run over the whole joined
  // sequence, so the join leaves no step. The container's frame count only
  // balances the halves: each pass reads what is really there.
  const int64_t split = info.frame_count / 2;
  const bool halves = !frames_out && options.parallel && split >= kMinHalfFrames && std::thread::hardware_concurrency() >= 2;
  OnlinePass later;
  std::exception_ptr later_error;
  std::thread second;
  if (halves) {
    second = std::thread([&] {
      try {
        VideoReader rb(video);
        int64_t pts = 0, skipped = 0;
        while (skipped < split && rb.skip(pts)) ++skipped;
        if (skipped < split) return;  // fewer frames than the container says: the first pass reads them all
        const auto next_b = [&](Frame& f) { return rb.read(f); };
        later = online_pass(next_b, model, detector, options, keys, static_cast<size_t>(split), progress);
      } catch (...) {
        later_error = std::current_exception();
      }
    });
  }
  int64_t taken = 0;
  const auto next_a = [&](Frame& f) { return (!halves || taken < split) && next(f) && (++taken, true); };
  OnlinePass pass;
  try {
    pass = online_pass(next_a, model, detector, options, keys, 0, progress);
  } catch (...) {
    if (second.joinable()) second.join();
    throw;
  }
  if (second.joinable()) second.join();
  if (later_error) std::rethrow_exception(later_error);
  Track track = finish_offline(halves ? join(std::move(pass), std::move(later)) : std::move(pass), info.fps, model,
                               options, keyframes);
  track.video = video;
  return track;
}

}  // namespace facebooth
