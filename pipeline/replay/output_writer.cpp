// Output writer (stages.h): the composites in output order — held over
// repeated target frames, measured, encoded.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/common/progress.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/stages.h"

namespace facebooth {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

VideoWriterOptions output_options(const ReplayOptions& o, const RetimedPairs& rp, const TrackedClip& source,
                                  const TrackedClip& target) {
  VideoWriterOptions vo;
  const ClipTiming& out_time = rp.output_time();
  vo.fps = out_time.fps;
  vo.variable_frame_rate = out_time.variable;  // a variable rate keeps its timestamps, frame for frame
  vo.crf = o.crf;
  // The sound from the output's first frame on, on the audio's own clock: a
  // clip whose picture starts later than its sound (VideoInfo::start_s) keeps them in step.
  if (o.audio != AudioChoice::None) {
    const bool from_target = o.audio == AudioChoice::Target;
    const VideoInfo info = probe(from_target ? target.video : source.video);
    if (info.audio) {
      vo.audio_from = info.path;
      const bool follows_target = o.retime != RetimeDirection::TargetToSource;  // the output's clock
      const Pairing& first_pair = rp.pairs[0];
      const double first =
          from_target ? (follows_target ? 0.0 : rp.target_time.times_s[static_cast<size_t>(first_pair.target)])
                      : (follows_target ? rp.source_time.times_s[static_cast<size_t>(first_pair.source)] : 0.0);
      vo.audio_offset_s = info.start_s + first;
    }
  }
  return vo;
}

OutputWriter::OutputWriter(const std::string& output, cv::Size size, const VideoWriterOptions& video,
                           const TrackedClip& source, const TrackedClip& target, const ReplayOptions& options,
                           const RetimedPairs& pairs, const std::vector<uint8_t>& tracked)
    : progress_("blend " + output, static_cast<int64_t>(pairs.pairs.size()), options.quiet),
      writer_(output, size.width, size.height, video),
      target_(target),
      options_(options),
      pairs_(pairs),
      tracked_(tracked),
      size_(size),
      self_(fs::weakly_canonical(source.video) == fs::weakly_canonical(target.video)) {}

OutputWriter::~OutputWriter() = default;

cv::Rect OutputWriter::face_box(size_t t) const {
  const auto& pt = target_.track.frames[t].landmarks.pt;
  const cv::Rect r = cv::boundingRect(std::vector<cv::Point2f>(pt.begin(), pt.end()));
  const int pad = std::max(r.width, r.height) / 5;
  return cv::Rect(r.x - pad, r.y - pad, r.width + 2 * pad, r.height + 2 * pad);
}

// A target frame that repeats the last one composited gets that composite
// again (its background this frame's own): the film stands still here, so
// does the face. Decided in output order, where the frames are written.
bool OutputWriter::hold(size_t k, Composite& c) {
  const bool hold = options_.hold_repeated_frames && options_.method != BlendMethod::Classic && tracked_[k] &&
                    !held_target_.empty() &&
                    repeats_frame(c.target, held_target_, face_box(static_cast<size_t>(pairs_.pairs[k].target)));
  if (hold) {
    // All that the held composite changed comes back: its region and what
    // was painted beside it (the target's brows and eye fringes), which
    // would otherwise show again while the film stands still.
    c.out = c.target.clone();
    cv::Mat changed, unchanged;
    cv::absdiff(held_out_, held_target_, changed);
    cv::inRange(changed, cv::Scalar::all(0), cv::Scalar::all(0), unchanged);
    held_out_.copyTo(c.out, ~unchanged);
    c.region = held_region_;
    ++held_;
  } else {
    uncovered_ += c.uncovered;
    source_foreign_ += c.source_foreign;
    strands_filled_ += c.strands_filled;
    target_front_ += c.target_front;
    target_brows_erased_ += c.target_brows_erased;
    target_eyes_erased_ += c.target_eyes_erased;
    target_brows_kept_ += c.target_brows_kept;
    target_beard_ += c.target_beard;
    add_figures(k, c);
  }
  if (!tracked_[k]) {
    held_target_.release();
  } else if (!hold && options_.method != BlendMethod::Classic) {
    // Shared, not copied: nothing writes into a decoded frame or a composite
    // after this (a held frame is composited into a clone).
    held_target_ = c.target;
    held_out_ = c.out;
    held_region_ = c.region;
  }
  return hold;
}

// A target occluder smaller than this (pixels) is not judged: a few
// glasses-like pixels of a face without glasses.
constexpr int64_t kOccluderMinPixels = 50;

void OutputWriter::add_figures(size_t k, const Composite& c) {
  foreign_composited_ += c.foreign_composited;
  if (c.foreign_composited > foreign_worst_) {
    foreign_worst_ = c.foreign_composited;
    foreign_worst_frame_ = static_cast<int64_t>(k);
  }
  if (c.occluder_pixels >= kOccluderMinPixels && std::isfinite(c.occluder_kept)) {
    occluder_kept_sum_ += c.occluder_kept;
    ++occluder_frames_;
    if (c.occluder_worst_side < occluder_worst_side_ || occluder_worst_frame_ < 0) {
      occluder_worst_side_ = c.occluder_worst_side;
      occluder_worst_frame_ = static_cast<int64_t>(k);
    }
  }
}

void OutputWriter::write(size_t k, Composite& c) {
  align_seconds += c.align_s;
  blend_seconds += c.blend_s;
  const Clock::time_point th = Clock::now();
  hold(k, c);
  if (tracked_[k] && self_) {
    psnr_sum_ += psnr_inside(c.out, c.target, c.region);
    ++psnr_n_;
  }
  blend_seconds += seconds_since(th);
  if (options_.flicker) {
    const Clock::time_point tf = Clock::now();
    flicker_.add(c.target, {c.out}, c.region);  // on the face's crop (FaceFlickerMeter)
    flicker_seconds += seconds_since(tf);
  }
  const Clock::time_point te = Clock::now();
  const ClipTiming& out_time = pairs_.output_time();
  if (out_time.variable) writer_.write(c.out, out_time.pts_us[k]);
  else writer_.write(c.out);
  encode_seconds += seconds_since(te);
  progress_.advance();
  if (options_.on_progress)
    options_.on_progress("blend", static_cast<double>(k + 1) / static_cast<double>(pairs_.pairs.size()));
}

void OutputWriter::finish(ReplayResult& result) {
  const Clock::time_point te = Clock::now();
  result.frames = writer_.finish(pairs_.output_time().end_us);
  encode_seconds += seconds_since(te);
  progress_.finish();
  result.stage_seconds["blend"] = blend_seconds;
  result.stage_seconds["encode"] = encode_seconds;
  if (options_.flicker) result.stage_seconds["flicker"] = flicker_seconds;
  if (options_.flicker && flicker_.frames() >= 2) {
    try {
      result.metrics["flicker"] = flicker_.flicker();
    } catch (const Error&) {
      // A perfectly still target has no flicker scale; leave the metric out.
    }
  }
  // Identical pixels give +inf; JSON has no infinity, and 100 dB is "exact" for 8 bits.
  if (psnr_n_) result.metrics["psnr_face"] = std::min(100.0, psnr_sum_ / psnr_n_);
  if (options_.method != BlendMethod::Classic) {
    result.metrics["uncovered_composited"] = static_cast<double>(uncovered_);
    result.metrics["held_frames"] = static_cast<double>(held_);
    const double n = std::max<double>(1, static_cast<double>(pairs_.pairs.size()));
    if (options_.parse) {  // per written frame: what the parse kept out of, and in front of, the new face
      result.metrics["source_foreign_px"] = static_cast<double>(source_foreign_) / n;
      result.metrics["source_strands_filled_px"] = static_cast<double>(strands_filled_) / n;
      result.metrics["target_front_px"] = static_cast<double>(target_front_) / n;
      result.metrics["target_brows_erased_px"] = static_cast<double>(target_brows_erased_) / n;
      result.metrics["target_eyes_erased_px"] = static_cast<double>(target_eyes_erased_) / n;
      result.metrics["target_brows_kept_px"] = static_cast<double>(target_brows_kept_) / n;
      result.metrics["target_beard_px"] = static_cast<double>(target_beard_) / n;
    }
    if (options_.parse || options_.flicker) {  // the fault figures (the clips were parsed)
      result.metrics["source_foreign_composited_px"] = static_cast<double>(foreign_composited_) / n;
      result.metrics["source_foreign_worst_frame"] = static_cast<double>(foreign_worst_frame_);
      if (occluder_frames_) {
        result.metrics["target_occluder_kept"] = occluder_kept_sum_ / static_cast<double>(occluder_frames_);
        result.metrics["target_occluder_worst_side"] = occluder_worst_side_;
        result.metrics["target_occluder_worst_frame"] = static_cast<double>(occluder_worst_frame_);
        result.metrics["target_occluder_frames"] = static_cast<double>(occluder_frames_);
      }
    }
  }
}

}  // namespace facebooth
