// Streaming replay (replay.h): replay()'s stages on a sliding window, fed the
// source take frame by frame while it records.
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"
#include "pipeline/replay/stages.h"
#include "pipeline/replay/two_threads.h"

namespace facebooth {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Pointers to frames lo … hi − 1 of `v` (null where `have` says no), for the one-frame smoothings.
template <class T, class Have>
std::vector<const T*> window_of(const std::vector<T>& v, size_t lo, size_t hi, Have have) {
  std::vector<const T*> w;
  for (size_t u = lo; u < hi; ++u) w.push_back(have(u) ? &v[u] : nullptr);
  return w;
}

}  // namespace

std::string stream_unsupported(const ReplayOptions& o) {
  if (o.retime == RetimeDirection::TargetToSource)
    return "retime target->source follows the source's frames, known only at the take's end";
  if (o.audio == AudioChoice::Source) return "audio from the source comes from the finished take";
  if (o.method == BlendMethod::Classic) return "the classic swap has no seam to stream";
  if (o.method == BlendMethod::MaskSeam) return "the mask seam comparator is whole-clip only";
  return "";
}

struct StreamingReplay::Impl {
  struct Item {
    Frame frame;
    FaceState state;
    Eigen::VectorXf identity;
    Eigen::Matrix3Xf offsets;
  };

  Impl(const TrackedClip& target_clip, std::string source_video, double fps, const std::string& output_path,
       const ReplayOptions& options, const StreamOptions& stream, const FaceModel& face_model)
      : o(options),
        so(stream),
        model(face_model),
        target(target_clip),
        output(output_path),
        source_fps(fps),
        target_frames(target_clip.video, target_clip.track.frames.size()) {
    const std::string why = stream_unsupported(o);
    if (!why.empty()) throw Error("stream", why);
    if (!(fps > 0)) throw Error(source_video, "streaming replay: the source's frame rate must be positive");
    if (target.track.tracked_count() == 0) throw Error(target.video, "no face found in any frame");
    target.frames.clear();
    source.video = std::move(source_video);
    source.track.fps = fps;
    source.track.model_hash = target.track.model_hash;
    worker = std::thread([this] { run(); });
  }

  // The stages made, on the worker (the constructor stays quick: the daemon
  // makes it as the camera starts).
  void init() {
    size = cv::Size(target.track.width, target.track.height);
    if (size.area() == 0) {
      const VideoInfo info = probe(target.video);
      size = cv::Size(info.width, info.height);
    }
    if ((size.width & 1) || (size.height & 1))
      throw Error(target.video, "odd frame size " + std::to_string(size.width) + "x" + std::to_string(size.height) +
                                    " (H.264 4:2:0 needs even sizes)");
    T = target.track.frames.size();
    pairs.direction = o.retime;
    pairs.target_time = clip_timing(target);
    pairs.pairs.assign(T, Pairing{});
    tracked.assign(T, 0);
    target_lips = lip_sequence(target.track, model);
    region = face_region(o, model, target, size);
    want_parse = o.parse || o.flicker;
    samples.frames.resize(T);
    samples.kept.resize(T);
    raw_gain.resize(T);
    raw_occluded.resize(T);
    raw_membrane.resize(T);
    membranes.frames.resize(T);
    labels.source.resize(T);
    problem.vertex_count = model.vertex_count();
    problem.edges = mesh_edges(model.topology());
    problem.target_hard = region.boundary;
    problem.temporal = o.method != BlendMethod::FrameSeam;
    problem.source.resize(T);
    problem.target.resize(T);
    problem.active.resize(T);
    problem.source_hard.resize(T);
    seam.emplace(problem, so.seam_window, so.seam_step);
    debug.emplace(o.debug_dir, o.debug_frames, T);
    out.emplace(output, size, output_options(o, pairs, source, target), source, target, o, pairs, tracked);
  }

  ~Impl() {
    {
      std::lock_guard<std::mutex> lock(mu);
      aborted = true;
    }
    changed.notify_all();
    if (worker.joinable()) worker.join();
  }

  // --- the worker --------------------------------------------------------------

  void run() {
    try {
      init();
      if (want_parse) {  // the target's model first: it is the same clip take after take
        parse.emplace();
        parse->source_options.pixels_per_iod = 32;
        parse->target = target_parse_model(target, model, parse->target_options);
      }
      for (;;) {
        std::deque<Item> items;  // every frame queued: a backlog is sampled on both threads at once
        {
          std::unique_lock<std::mutex> lock(mu);
          changed.wait(lock, [&] { return aborted || ended || !queue.empty(); });
          if (aborted) return;
          if (queue.empty()) break;  // ended, all taken
          items.swap(queue);
        }
        const Clock::time_point tb = Clock::now();
        for (Item& item : items) take(std::move(item));
        advance(false);
        busy_s += seconds_since(tb);
      }
      if (source.track.tracked_count() == 0) throw Error(source.video, "no face found in any frame");
      retime->finish();
      advance(true);
      finish_output();
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu);
      error = std::current_exception();
    }
  }

  void take(Item item) {
    const size_t idx = source.track.frames.size();
    if (idx == 0 && item.identity.size() == 0)
      throw Error(source.video, "streaming replay: the first frame came without the tracker's identity");
    if (idx == 0) {
      source.track.width = item.frame.image.cols;
      source.track.height = item.frame.image.rows;
    }
    source.track.frames.push_back(item.state);
    source.track.pts_us.push_back(item.frame.pts_us);
    source_images[idx] = item.frame.image;
    // The take is written at the camera's constant rate: frame k is at k / fps (clip_timing's constant rate).
    source_times.push_back(static_cast<double>(idx) / source_fps);
    // The identity (weights and offsets) is the tracker's until the first
    // pair is sampled (the retime's lips made again with it when it
    // changes); then it stays.
    const bool changed_identity =
        item.identity.size() > 0 &&
        (source.track.identity.size() != item.identity.size() || source.track.identity != item.identity ||
         source.track.identity_offsets.size() != item.offsets.size() ||
         (item.offsets.size() > 0 && source.track.identity_offsets != item.offsets));
    if (!sampler && (changed_identity || !retime)) {
      if (changed_identity) {
        source.track.identity = item.identity;
        source.track.identity_offsets = item.offsets;
      }
      restart_retime();
    } else {
      feed_retime(idx);
    }
    if (item.state.tracked && tracked_frames.size() < static_cast<size_t>(std::max(so.parse_span, 1)))
      tracked_frames.push_back(idx);
  }

  // The source's parse model: parse_stage.cpp's picks (kParseModelFrames
  // spread over the first tracked frames, here at most parse_span of them).
  void build_source_parse() {
    const size_t span = tracked_frames.size(), n = std::min<size_t>(kParseModelFrames, span);
    std::vector<FaceInput> faces;
    for (size_t i = 0; i < n; ++i) {
      const size_t t = tracked_frames[i * span / n];
      FaceInput in;
      in.image = source_images.at(t);
      in.xy = source.track.vertices_2d(model, t);
      in.landmarks = source.track.frames[t].landmarks.pt;
      faces.push_back(std::move(in));
    }
    parse->source = build_parse_model(faces, &model.topology(), parse->source_options);
    parse_built = true;
    tracked_frames.clear();
  }

  Eigen::Matrix3Xf lip_of(size_t idx) {
    if (source.track.frames[idx].tracked) last_lip = lip_loop(model.topology().inner_lip_loop, source.track.face(model, idx));
    return last_lip;
  }

  void restart_retime() {
    RetimeOptions ro;
    ro.direction = o.retime;
    ro.target_fps = pairs.target_time.fps;
    ro.target_times_s = pairs.target_time.times_s;
    retime.emplace(target_lips, ro, source_fps, so.retime_horizon);
    last_lip = lip_loop(model.topology().inner_lip_loop, source.track.neutral_face(model));
    source_lips.clear();
    for (size_t t = 0; t < source.track.frames.size(); ++t) feed_retime(t);
  }

  void feed_retime(size_t idx) {
    source_lips.push_back(lip_of(idx));
    retime->push(source_lips.back(), source_times[idx]);
  }

  // Everything that the frames known so far allow, in stage order.
  void advance(bool final) {
    if (want_parse && !parse_built) {
      if (!final && tracked_frames.size() < static_cast<size_t>(std::max(so.parse_span, 1))) return;
      if (tracked_frames.empty()) throw Error(source.video, "no face found in any frame");
      build_source_parse();
    }
    const size_t ready = retime->ready();
    if (!sampler) {
      if (ready == 0) return;
      aligner.emplace(source, target, model, size);
      sampler.emplace(source, target, model, region, *aligner, o.colour, o.parse && parse ? &*parse : nullptr);
      compositor.emplace(source, target, model, o, pairs, *aligner, region, problem, labels, samples, membranes,
                         *debug, parse ? &*parse : nullptr);
      solvers.emplace_back(model.topology(), sampler->vertex_count());
      solvers.emplace_back(model.topology(), sampler->vertex_count());
    }
    for (size_t k = next_sample; k < ready; ++k) {
      pairs.pairs[k] = Pairing{retime->source_frame(k), static_cast<int>(k)};
      tracked[k] = both_tracked(source, target, pairs.pairs[k]);
    }
    sample_range(next_sample, ready);
    next_sample = ready;
    const auto lookahead = static_cast<size_t>(std::max(kOccluderReach, so.colour_lookahead));
    // At the end the frames left are cut at once (finish()): one cut, as replay() makes.
    while (next_seam < next_sample && (final || next_seam + lookahead < next_sample)) push_seam(next_seam++, !final);
    if (final) {
      seam->finish();
      after_cut();
    }
    release_source_images();
  }

  // The align pass for output frames a … b − 1 (two threads for more than one).
  void sample_range(size_t a, size_t b) {
    if (a >= b) return;
    for (size_t k = a; k < b; ++k) target_images[k] = target_frames.at(k);
    auto one = [&](size_t k, GainSolver& solver, double& secs) {
      if (!tracked[k]) {
        samples.frames[k] = sampler->unsampled();
      } else {
        FramePair fp;
        fp.k = k;
        fp.source = source_images.at(static_cast<size_t>(pairs.pairs[k].source));
        fp.target = target_images.at(k);
        AlignedFrame aligned;
        samples.frames[k] = sampler->sample(pairs.pairs[k], fp, solver, aligned, secs);
        samples.kept[k] = keep_aligned(aligned);
      }
      raw_gain[k] = log_gains(samples.frames[k].gain);
      raw_occluded[k] = samples.frames[k].occluded;
    };
    double helper_s = 0;
    if (b - a == 1) {
      one(a, solvers[0], align_s);
    } else {
      on_two_threads([&] { for (size_t k = a + 1; k < b; k += 2) one(k, solvers[1], helper_s); },
                     [&] { for (size_t k = a; k < b; k += 2) one(k, solvers[0], align_s); }, [] {});
    }
    align_s += helper_s;
  }

  // Frame j's occluders held in time and its gains smoothed (both over the
  // frames sampled so far), its seam inputs made and handed to the seam.
  void push_seam(size_t j, bool may_cut) {
    FrameSamples& f = samples.frames[j];
    {
      const size_t lo = j >= static_cast<size_t>(kOccluderReach) ? j - kOccluderReach : 0;
      const size_t hi = std::min(next_sample, j + kOccluderReach + 1);
      std::vector<std::vector<uint8_t>> flags(raw_occluded.begin() + static_cast<long>(lo),
                                              raw_occluded.begin() + static_cast<long>(hi));
      majority_in_time(flags, kOccluderReach);
      f.occluded = std::move(flags[j - lo]);
      for (size_t v = 0; v < f.occluded.size(); ++v)
        if (f.occluded[v]) f.active[v] = 0;
    }
    if (o.colour == ColourMode::Auto) {
      const double sigma = ColourOptions{}.time_sigma;
      const auto reach = static_cast<size_t>(std::ceil(3 * sigma));
      const size_t lo = j >= reach ? j - reach : 0, hi = std::min(next_sample, j + reach + 1);
      GainField g = smoothed_gain_at(window_of(raw_gain, lo, hi, [](size_t) { return true; }), j - lo, sigma);
      if (!g.gain.empty()) f.gain = std::move(g);
    }
    problem.source[j] = apply_gain(f.source, f.gain);
    problem.target[j] = std::move(f.target);
    problem.active[j] = std::move(f.active);
    problem.source_hard[j] = std::move(f.source_hard);
    f.source = {};
    f.target = {};
    f.active = {};
    f.source_hard = {};
    // What is left of the frame's samples (gains, xy, visible, trusted) is the blend's.
    const size_t gain_reach = static_cast<size_t>(std::ceil(3 * ColourOptions{}.time_sigma));
    if (j >= gain_reach) raw_gain[j - gain_reach] = {};
    if (j >= static_cast<size_t>(kOccluderReach)) raw_occluded[j - kOccluderReach] = {};
    if (seam->push(problem.source[j], problem.target[j], problem.active[j], problem.source_hard[j], may_cut))
      after_cut();
  }

  // A cut ran: the frames it fixed get their labels and membranes; with the
  // latest cut's labels after them, they are composited and written.
  void after_cut() {
    const Topology& topo = model.topology();
    const BlendOptions membrane = membrane_options(o.membrane, o.colour);
    const size_t fixed = seam->fixed();
    for (size_t j = labels_read; j < fixed; ++j) {
      labels.source[j] = seam->labels(j);
      if (tracked[j]) raw_membrane[j] = frame_membrane(problem, labels.source[j], samples.frames[j], topo, j, membrane);
      add_seam_figures(j);
    }
    labels_read = fixed;
    if (next_composite >= fixed) return;
    // The frames after the fixed ones, with the latest cut's labels, within the membrane's reach.
    const auto reach = static_cast<size_t>(std::ceil(3 * kMembraneSigma));
    std::map<size_t, VertexMembrane> tentative;
    for (size_t j = fixed; j < std::min(seam->pushed(), fixed + reach); ++j)
      if (tracked[j] && !seam->labels(j).empty())
        tentative[j] = frame_membrane(problem, seam->labels(j), samples.frames[j], topo, j, membrane);
    for (size_t k = next_composite; k < fixed; ++k) {
      if (!tracked[k]) continue;
      const size_t lo = k >= reach ? k - reach : 0, hi = std::min(seam->pushed(), k + reach + 1);
      std::vector<const VertexMembrane*> w;
      for (size_t u = lo; u < hi; ++u) {
        if (u < fixed) w.push_back(tracked[u] ? &raw_membrane[u] : nullptr);
        else {
          const auto it = tentative.find(u);
          w.push_back(it == tentative.end() ? nullptr : &it->second);
        }
      }
      membranes.frames[k] = raw_membrane[k];
      membranes.frames[k].r = smoothed_membrane_at(w, k - lo, kMembraneSigma);
    }
    composite_range(next_composite, fixed);
    next_composite = fixed;
  }

  // The seam figures of `facebooth eval` (seam_metrics.cpp's definitions), summed frame by frame.
  void add_seam_figures(size_t j) {
    const std::vector<uint8_t>& lab = labels.source[j];
    std::vector<uint8_t> on_seam(lab.size(), 0);
    for (const auto& e : problem.edges)
      if (bool(lab[static_cast<size_t>(e[0])]) != bool(lab[static_cast<size_t>(e[1])]))
        on_seam[static_cast<size_t>(lab[static_cast<size_t>(e[0])] ? e[0] : e[1])] = 1;
    for (size_t i = 0; i < lab.size(); ++i)
      if (on_seam[i]) {
        seam_difference_sum += cv::norm(cv::Vec3d(problem.source[j][i]) - cv::Vec3d(problem.target[j][i]));
        ++seam_difference_n;
      }
    if (j > 0) {
      size_t both = 0, changed_n = 0;
      for (size_t i = 0; i < lab.size(); ++i) {
        if (!prev_active[i] || !problem.active[j][i]) continue;
        ++both;
        changed_n += bool(prev_labels[i]) != bool(lab[i]);
      }
      if (both > 0) {
        change_sum += static_cast<double>(changed_n) / static_cast<double>(both);
        ++change_pairs;
      }
    }
    prev_labels = lab;
    prev_active = problem.active[j];
  }

  // Frames a … b − 1 composited (two threads for more than one) and written
  // in order, eight at a time (a backlog at the take's end holds no more).
  void composite_range(size_t from, size_t to) {
    constexpr size_t kBatch = 8;
    for (size_t a = from; a < to; a += kBatch) composite_batch(a, std::min(to, a + kBatch));
  }
  void composite_batch(size_t a, size_t b) {
    std::vector<Composite> done(b - a);
    auto one = [&](size_t k) {
      FramePair fp;
      fp.k = k;
      fp.target = target_images.at(k);
      if (compositor->needs_source(k)) fp.source = source_images.at(static_cast<size_t>(pairs.pairs[k].source));
      done[k - a] = compositor->composite(fp);
    };
    if (b - a == 1) one(a);
    else on_two_threads([&] { for (size_t k = a + 1; k < b; k += 2) one(k); },
                        [&] { for (size_t k = a; k < b; k += 2) one(k); }, [] {});
    const auto reach = static_cast<size_t>(std::ceil(3 * kMembraneSigma));
    for (size_t k = a; k < b; ++k) {
      out->write(k, done[k - a]);
      done[k - a] = Composite{};
      ++written;
      // Frame k is written: what only it needed goes.
      samples.frames[k] = FrameSamples{};
      samples.kept[k] = KeptAligned{};
      labels.source[k] = {};
      membranes.frames[k] = VertexMembrane{};
      problem.source[k] = {};
      problem.target[k] = {};
      problem.active[k] = {};
      problem.source_hard[k] = {};
      target_images.erase(k);
      if (k >= reach) raw_membrane[k - reach] = VertexMembrane{};
    }
  }

  // Source frames no pair still to be sampled or composited can use: those
  // before the newest final pair's, less the ones an unwritten frame will
  // align again (no kept alignment, a debug frame). Until the source's parse
  // model is made every frame is kept (its picks are not all known yet).
  void release_source_images() {
    if ((want_parse && !parse_built) || source_images.empty()) return;
    size_t keep_from = source_images.rbegin()->first;
    const size_t ready = retime->ready();
    if (ready > 0) keep_from = std::min(keep_from, static_cast<size_t>(retime->source_frame(ready - 1)));
    for (size_t k = next_composite; k < next_sample; ++k)
      if (compositor && compositor->needs_source(k)) keep_from = std::min(keep_from, static_cast<size_t>(pairs.pairs[k].source));
    while (!source_images.empty() && source_images.begin()->first < keep_from) source_images.erase(source_images.begin());
  }

  void finish_output() {
    pairs.retime = retime->map();
    pairs.source_time = clip_timing(source);
    pairs.source_lip = lower_lip_signal(source_lips, model.topology());
    pairs.target_lip = lower_lip_signal(target_lips, model.topology());
    debug->retime(pairs);
    out->finish(result);
    result.output = output;
    result.retime = pairs.retime;
    result.stage_seconds["align"] = align_s + out->align_seconds;
    result.metrics["cover_scale"] = aligner ? aligner->cover_scale() : 1.0;
    result.metrics["seam_colour_difference"] =
        seam_difference_n ? seam_difference_sum / static_cast<double>(seam_difference_n)
                          : std::numeric_limits<double>::quiet_NaN();
    result.metrics["label_change_rate"] = change_pairs ? change_sum / static_cast<double>(change_pairs) : 0.0;
    result.metrics["lambda"] = seam->lambda();
    result.metrics["stream_seam_cuts"] = seam->cuts();
    result.stage_seconds["stream_busy"] = busy_s;
  }

  // --- state ---------------------------------------------------------------------
  ReplayOptions o;
  StreamOptions so;
  const FaceModel& model;
  TrackedClip target, source;
  std::string output;
  double source_fps;
  FrameCursor target_frames;
  cv::Size size;
  size_t T = 0;
  RetimedPairs pairs;
  std::vector<uint8_t> tracked;
  std::vector<Eigen::Matrix3Xf> target_lips, source_lips;
  Eigen::Matrix3Xf last_lip;
  std::vector<double> source_times;
  FaceRegion region;
  bool want_parse = false, parse_built = false;
  std::optional<ParseModels> parse;
  std::vector<size_t> tracked_frames;  // the first parse_span tracked source frames, until the parse model is made
  std::optional<OnlineRetime> retime;
  std::optional<PairAligner> aligner;
  std::optional<VertexSampler> sampler;
  std::vector<GainSolver> solvers;
  VertexSamples samples;
  std::vector<LogGainField> raw_gain;  // the align pass's gains, as logs (smoothed in time frame by frame)
  std::vector<std::vector<uint8_t>> raw_occluded;
  std::vector<VertexMembrane> raw_membrane;
  SeamProblem problem;
  std::optional<SlidingSeam> seam;
  SeamLabels labels;
  Membranes membranes;
  std::optional<ReplayDebug> debug;
  std::optional<FrameCompositor> compositor;
  std::optional<OutputWriter> out;
  std::map<size_t, cv::Mat> source_images, target_images;
  size_t next_sample = 0, next_seam = 0, next_composite = 0, labels_read = 0;
  double seam_difference_sum = 0, change_sum = 0;
  size_t seam_difference_n = 0, change_pairs = 0;
  std::vector<uint8_t> prev_labels, prev_active;
  double align_s = 0, busy_s = 0;  // busy: the worker's time on the frames as they came (not waiting for them)
  ReplayResult result;
  std::atomic<int64_t> written{0};

  mutable std::mutex mu;
  std::condition_variable changed;
  std::deque<Item> queue;
  bool ended = false, aborted = false;
  std::exception_ptr error;
  std::thread worker;  // last: started once everything above is made
};

StreamingReplay::StreamingReplay(const TrackedClip& target, std::string source_video, double source_fps,
                                 const std::string& output, const ReplayOptions& options, const StreamOptions& stream,
                                 const FaceModel& model)
    : impl_(std::make_unique<Impl>(target, std::move(source_video), source_fps, output, options, stream, model)) {}

StreamingReplay::~StreamingReplay() = default;

void StreamingReplay::push(const Frame& frame, const FaceState& state, const Eigen::VectorXf& identity,
                           const Eigen::Matrix3Xf& identity_offsets) {
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    if (impl_->ended || impl_->error) return;  // a failed replay says why at finish()
    impl_->queue.push_back(Impl::Item{frame, state, identity, identity_offsets});
  }
  impl_->changed.notify_all();
}

ReplayResult StreamingReplay::finish() {
  const Clock::time_point t0 = Clock::now();
  size_t queued = 0;
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    impl_->ended = true;
    queued = impl_->queue.size();
  }
  const int64_t written_then = impl_->written.load();
  impl_->changed.notify_all();
  if (impl_->worker.joinable()) impl_->worker.join();
  if (impl_->error) std::rethrow_exception(impl_->error);
  ReplayResult r = impl_->result;
  // What was left when the take ended: the window's frames, and source frames not yet taken in.
  r.stage_seconds["stream_finish"] = seconds_since(t0);
  r.metrics["stream_frames_left_at_end"] = static_cast<double>(r.frames - written_then);
  r.metrics["stream_queued_at_end"] = static_cast<double>(queued);
  return r;
}

int64_t StreamingReplay::written() const { return impl_->written.load(); }

size_t StreamingReplay::queued() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->queue.size();
}

ReplayResult stream_replay_file(const TrackedClip& source, const TrackedClip& target, const std::string& output,
                                const ReplayOptions& options, const StreamOptions& stream, const FaceModel& model) {
  if (source.track.tracked_count() == 0) throw Error(source.video, "no face found in any frame");
  const ClipTiming timing = clip_timing(source);
  if (timing.variable) throw Error(source.video, "streaming replay: a take has a constant frame rate, this clip does not");
  StreamingReplay s(target, source.video, timing.fps, output, options, stream, model);
  VideoReader reader(source.video);
  Frame f;
  size_t k = 0;
  while (k < source.track.frames.size() && reader.read(f)) {
    // A file decodes faster than it is composited: a few frames ahead at
    // most, so memory stays the window's (a take's camera paces itself).
    while (s.queued() > 4) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    s.push(f, source.track.frames[k], source.track.identity, source.track.identity_offsets);
    f = Frame{};  // the pushed frame's pixels are the replay's now
    ++k;
  }
  if (k < source.track.frames.size())
    throw Error(source.video, "has " + std::to_string(k) + " frames but its track has " +
                                  std::to_string(source.track.frames.size()));
  return s.finish();
}

}  // namespace facebooth
