// Blend pass (stages.h): each frame pair composited (§6) on two threads,
// written in output order.
#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>

#include "pipeline/quality/quality.h"
#include "pipeline/replay/stages.h"
#include "pipeline/replay/two_threads.h"

namespace facebooth {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

FrameCompositor::FrameCompositor(const TrackedClip& source, const TrackedClip& target, const FaceModel& model,
                                 const ReplayOptions& options, const RetimedPairs& pairs, const PairAligner& aligner,
                                 const FaceRegion& region, const SeamProblem& problem, const SeamLabels& labels,
                                 VertexSamples& samples, const Membranes& membranes, const ReplayDebug& debug,
                                 const ParseModels* parse)
    : source_(source),
      target_(target),
      topology_(model.topology()),
      options_(options),
      pairs_(pairs),
      aligner_(aligner),
      region_(region),
      problem_(problem),
      labels_(labels),
      samples_(samples),
      membranes_(membranes),
      debug_(debug),
      parse_(parse),
      skin_(skin_vertices(model)) {}

bool FrameCompositor::needs_source(size_t k) const {
  // (a debug frame is aligned again: a kept alignment has no source_xy for seam_source_N.png)
  return both_tracked(source_, target_, pairs_.pairs[k]) &&
         (options_.method == BlendMethod::Classic || samples_.kept[k].empty() || debug_.drawn(k));
}

Composite FrameCompositor::composite(const FramePair& fp) const {
  const Pairing& p = pairs_.pairs[fp.k];
  Composite r;
  r.out = fp.target;
  r.region = cv::Mat::zeros(aligner_.size(), CV_8U);
  const Clock::time_point tb = Clock::now();
  if (both_tracked(source_, target_, p)) {
    if (options_.method == BlendMethod::Classic) {
      const auto& sl = source_.track.frames[static_cast<size_t>(p.source)].landmarks.pt;
      const auto& tl = target_.track.frames[static_cast<size_t>(p.target)].landmarks.pt;
      r.out = classic_swap(fp.source, sl, fp.target, tl);
      r.region = landmark_hull_mask(aligner_.size(), tl);
    } else {
      seam_blend(fp, p, r);
    }
  }
  r.blend_s += seconds_since(tb);
  r.target = fp.target;
  return r;
}

// The seam's region of the aligned, colour-matched source over the target,
// with the frame's membrane.
void FrameCompositor::seam_blend(const FramePair& fp, const Pairing& p, Composite& r) const {
  const size_t k = fp.k;
  const FrameSamples& s = samples_.frames[k];
  KeptAligned& kept = samples_.kept[k];
  const FaceState& target_face = target_.track.frames[static_cast<size_t>(p.target)];
  const auto& target_landmarks = target_face.landmarks.pt;
  const double iod = inter_ocular(target_face);
  // Composited in the face's window of the frame (composite_window), pasted
  // back after: the frame's other pixels are the target's, and nothing of a
  // 1080p frame but the face's neighbourhood is masked, painted or parsed.
  // A debug frame is composited whole, so its PNGs are frame-sized.
  const cv::Rect frame(0, 0, fp.target.cols, fp.target.rows);
  const Clock::time_point ta = Clock::now();
  AlignedFrame a;
  cv::Rect window = frame;
  if (kept.empty() || debug_.drawn(k)) {
    a = aligner_.align(p, fp.source);
    if (!debug_.drawn(k)) {
      const cv::Rect drawn = drawn_box(a);
      if (drawn.area() > 0) {
        window = composite_window(drawn, a.target_xy, a.visible, target_landmarks, iod, topology_, parse_,
                                  fp.target.size());
        a = crop_aligned(a, window);
      }
    }
  } else {
    window = composite_window(kept.box, s.xy, s.visible, target_landmarks, iod, topology_, parse_, fp.target.size());
    a = restore_aligned(kept, window, s.xy, s.visible);
  }
  kept = KeptAligned{};  // used once
  const double da = seconds_since(ta);
  r.align_s += da;
  r.blend_s -= da;
  const cv::Mat target = fp.target(window);
  std::array<cv::Point2f, 68> landmarks = target_landmarks;
  for (auto& q : landmarks) q -= cv::Point2f(static_cast<float>(window.x), static_cast<float>(window.y));
  FaceParse source_parse, target_parse;
  // The source parsed again pixel by pixel (before the gain: in the source's
  // colours) where its hair or hands reached a vertex of this frame in the
  // first pass, or for the fault figures.
  if (parse_ && (s.foreign > 0 || s.filled > 0 || options_.flicker))
    source_parse = parse_aligned_source(*parse_, topology_, a);
  // Its hair down a cheek painted over, as the vertex pass did (it keeps
  // its alignments unpainted: the same parse, the same paint).
  cv::Mat strands;
  if (source_parse.valid) {
    strands = hanging_strands(source_parse, eye_line(topology_, a.target_xy));
    if (options_.parse) r.strands_filled = fill_strands(a.image, source_parse, strands, a.coverage);
  }
  if (options_.colour == ColourMode::Auto) apply_gain_in_place(a.image, a.coverage, topology_, a.target_xy, s.gain);
  BlendInput in;
  in.topology = &topology_;
  in.xy = a.target_xy;
  in.visible = a.visible;
  in.source_label = labels_.source[k];
  in.aligned_source = a.image;
  in.target = target;
  in.valid = valid_source(a, kValidMargin);
  cv::Mat foreign;
  if (source_parse.valid) {  // the source's hair, occluders and background never enter the target
    foreign = foreign_mask(source_parse, eye_line(topology_, a.target_xy), strands);
    foreign.setTo(0, brow_guard(topology_, a.target_xy, iod, foreign.size(), &source_parse));
    if (options_.parse) {
      r.source_foreign = cv::countNonZero(foreign & in.valid);
      in.valid.setTo(0, foreign);
    }
  }
  in.vertex_membrane = membranes_.frames[k].r;
  BlendOptions bo;  // the feather grows with the face: a residual step is spread, not shown
  bo.membrane = options_.membrane;
  bo.feather_px = static_cast<float>(std::clamp(0.06 * iod, 2.0, 10.0));
  BlendOutput b = blend_frame(in, bo);
  r.uncovered = cv::countNonZero(b.region & (a.coverage == 0));
  if (parse_) {  // the target's glasses, hands and hair stay in front of the new face, whole
    target_parse = parse_target(*parse_, topology_, target, a, landmarks);
    if (target_parse.valid && options_.parse) {
      const BrowSides sides = brow_sides(topology_, a.target_xy, parse_->source.brows_under_hair);
      r.target_brows_erased = erase_target_brows(b.image, b.region, target_parse, &sides, target, bo.feather_px);
      r.target_eyes_erased = erase_target_eye_fringes(b.image, b.region, target_parse, target, bo.feather_px);
      r.target_brows_kept = overlay_target_brows(b.image, target, b.region, target_parse, sides);
      r.target_beard = overlay_target_beard(b.image, target, b.region, target_parse, topology_, a.target_xy);
      r.target_front = overlay_target_front(b.image, target, b.region, target_parse);
    }
  }
  if (!foreign.empty() && options_.flicker) r.foreign_composited = cv::countNonZero(foreign & b.region);
  if (target_parse.valid && options_.flicker) {  // the fault figures, when asked for
    const OccluderKept kept = occluder_kept(b.image, target, rim_labels(target_parse, target), b.region);
    r.occluder_pixels = kept.pixels;
    r.occluder_kept = kept.kept;
    r.occluder_worst_side = kept.worst_side;
  }
  if (window == frame) {
    r.out = b.image;
    r.region = b.region;
  } else {
    r.out = fp.target.clone();
    b.image.copyTo(r.out(window));
    b.region.copyTo(r.region(window));  // r.region: frame-sized zeros (composite())
  }
  if (debug_.drawn(k)) {
    ReplayDebug::FrameView view;
    view.k = k;
    view.target = &fp.target;
    view.source = &fp.source;
    view.aligned = &a;
    view.input = &in;
    view.output = &b;
    view.active = &problem_.active[k];
    view.labels = &labels_.source[k];
    view.hard = &problem_.source_hard[k];
    view.occluded = &s.occluded;
    view.mask = &region_.mask;
    view.gain = options_.colour == ColourMode::Auto ? &s.gain : nullptr;
    view.source_landmarks = &source_.track.frames[static_cast<size_t>(p.source)].landmarks.pt;
    if (source_parse.valid) view.source_parse = &source_parse;
    if (target_parse.valid) view.target_parse = &target_parse;
    debug_.composite(view, topology_, skin_);
  }
}

double blend_pass(const FrameCompositor& compositor, OutputWriter& out, const RetimedPairs& rp,
                  FrameCursor& source_frames, FrameCursor& target_frames) {
  const size_t T = rp.pairs.size();
  std::vector<uint8_t> want_source(T);
  for (size_t k = 0; k < T; ++k) want_source[k] = compositor.needs_source(k);
  // Decoding on its own thread, the encoder on GStreamer's; this thread and a
  // helper composite, frames taken as they come; this thread measures and
  // writes them in order (at most kBlendWindow frames apart), so the figures
  // and the file are as one thread makes them.
  PairPrefetcher frames(source_frames, target_frames, rp.frame_pairs(), want_source);
  constexpr size_t kBlendWindow = 6;
  std::mutex done_mutex;
  std::condition_variable done_changed;
  std::map<size_t, Composite> done;  // composited, not yet written
  size_t next_write = 0;
  bool stop = false;
  std::exception_ptr helper_error;
  double decode_wait = 0;
  // Writes every frame ready in order; with `wait`, until frame `until` is written.
  auto write_ready = [&](size_t until, bool wait) {
    for (;;) {
      Composite c;
      {
        std::unique_lock<std::mutex> lock(done_mutex);
        if (next_write >= until) return;
        if (wait) done_changed.wait(lock, [&] { return done.count(next_write) || helper_error || stop; });
        if (helper_error) std::rethrow_exception(helper_error);
        const auto it = done.find(next_write);
        if (it == done.end()) return;
        c = std::move(it->second);
        done.erase(it);
      }
      out.write(next_write, c);
      {
        std::lock_guard<std::mutex> lock(done_mutex);
        ++next_write;
      }
      done_changed.notify_all();
    }
  };
  auto helper = [&] {
    try {
      FramePair fp;
      for (;;) {
        {
          std::lock_guard<std::mutex> lock(done_mutex);
          if (stop) return;
        }
        if (!frames.next(fp)) return;
        Composite c = compositor.composite(fp);
        std::unique_lock<std::mutex> lock(done_mutex);
        done_changed.wait(lock, [&] { return stop || fp.k < next_write + kBlendWindow; });
        if (stop) return;
        done.emplace(fp.k, std::move(c));
        lock.unlock();
        done_changed.notify_all();
      }
    } catch (...) {  // kept for this thread's writer, which may be waiting for the frame that failed
      std::lock_guard<std::mutex> lock(done_mutex);
      helper_error = std::current_exception();
    }
    done_changed.notify_all();
  };
  auto main = [&] {
    FramePair fp;
    for (;;) {
      const Clock::time_point tw = Clock::now();
      if (!frames.next(fp)) break;
      decode_wait += seconds_since(tw);
      Composite c = compositor.composite(fp);
      {
        std::lock_guard<std::mutex> lock(done_mutex);
        done.emplace(fp.k, std::move(c));
      }
      write_ready(T, false);
    }
    write_ready(T, true);
  };
  auto stop_helper = [&] {
    {
      std::lock_guard<std::mutex> lock(done_mutex);
      stop = true;
    }
    done_changed.notify_all();
  };
  on_two_threads(helper, main, stop_helper);
  return decode_wait;
}

}  // namespace facebooth
