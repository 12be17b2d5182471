// The whole pipeline (replay.h): retime, align, seam, blend, encode.
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <iterator>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/align/align.h"
#include "pipeline/blend/blend.h"
#include "pipeline/colour/colour.h"
#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/common/progress.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/frame_stream.h"
#include "pipeline/replay/replay.h"
#include "pipeline/seam/seam.h"

namespace facebooth {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// The composite stays this many pixels inside what the aligned source covers.
constexpr int kValidMargin = 2;
// σ (frames) of the membrane's smoothing in time on the mesh.
constexpr double kMembraneSigma = 8.0;

// Distance between the eye centres (68-point landmarks 36–41, 42–47), pixels.
double inter_ocular(const FaceState& f) {
  cv::Point2f r(0, 0), l(0, 0);
  for (int i = 36; i < 42; ++i) r += f.landmarks.pt[static_cast<size_t>(i)];
  for (int i = 42; i < 48; ++i) l += f.landmarks.pt[static_cast<size_t>(i)];
  return cv::norm((r - l) * (1.0f / 6.0f));
}

struct Pairing {
  int source = 0, target = 0;
};

// The first alignment's pixels, kept for the blend pass (issue 13, item 2):
// what align_frame() drew, as runs — per row of its bounding box, the spans
// where coverage is 255, and those spans' pixels. The rest of the box is 0
// in both (align_frame draws nothing there) and is not stored: the whole box
// took 4 bytes a pixel, 0.56 MB a frame of bench_replay's 720p take; its
// drawn pixels take 3. Kept while their total stays under
// ReplayOptions::keep_aligned_bytes (bounded whatever the clip's length); the
// frames past it are aligned again.
struct KeptAligned {
  cv::Rect box;                              // the drawn pixels' bounding box; empty: not kept
  std::vector<std::array<int32_t, 3>> runs;  // (row in box, first column in box, length)
  std::vector<cv::Vec3b> pixels;             // the runs' pixels, run after run
  bool empty() const { return box.area() == 0; }
};
KeptAligned keep_aligned(const AlignedFrame& a) {
  const cv::Rect in_box = a.box & cv::Rect(0, 0, a.coverage.cols, a.coverage.rows);
  KeptAligned k;
  if (in_box.area() == 0) return k;
  const cv::Rect drawn = cv::boundingRect(a.coverage(in_box));
  if (drawn.area() == 0) return k;
  k.box = drawn + in_box.tl();
  size_t count = 0;  // sized exactly first: the vectors are kept, many at once
  size_t run_count = 0;
  for (int y = 0; y < k.box.height; ++y) {
    const uint8_t* c = a.coverage.ptr<uint8_t>(k.box.y + y) + k.box.x;
    for (int x = 0; x < k.box.width; ++x) {
      count += c[x] != 0;
      run_count += c[x] != 0 && (x == 0 || c[x - 1] == 0);
    }
  }
  k.runs.reserve(run_count);
  k.pixels.reserve(count);
  for (int y = 0; y < k.box.height; ++y) {
    const uint8_t* c = a.coverage.ptr<uint8_t>(k.box.y + y) + k.box.x;
    const cv::Vec3b* p = a.image.ptr<cv::Vec3b>(k.box.y + y) + k.box.x;
    for (int x = 0; x < k.box.width;) {
      if (!c[x]) {
        ++x;
        continue;
      }
      const int x0 = x;
      while (x < k.box.width && c[x]) k.pixels.push_back(p[x++]);
      k.runs.push_back({y, x0, x - x0});
    }
  }
  return k;
}
size_t kept_bytes(const KeptAligned& k) {
  return k.runs.capacity() * sizeof(k.runs[0]) + k.pixels.capacity() * sizeof(cv::Vec3b);
}
AlignedFrame restore_aligned(const KeptAligned& k, cv::Size size, const Eigen::Matrix2Xf& xy,
                             const std::vector<uint8_t>& visible) {
  AlignedFrame a;
  a.image = cv::Mat::zeros(size, CV_8UC3);
  a.coverage = cv::Mat::zeros(size, CV_8U);
  size_t at = 0;
  for (const auto& [y, x0, n] : k.runs) {
    std::copy_n(k.pixels.begin() + static_cast<std::ptrdiff_t>(at), n, a.image.ptr<cv::Vec3b>(k.box.y + y) + k.box.x + x0);
    std::fill_n(a.coverage.ptr<uint8_t>(k.box.y + y) + k.box.x + x0, n, uint8_t{255});
    at += static_cast<size_t>(n);
  }
  a.box = k.box;
  a.target_xy = xy;
  a.visible = visible;
  return a;
}

void write_png(const std::string& dir, const std::string& name, const cv::Mat& img) {
  std::vector<uchar> buf;
  cv::imencode(".png", img, buf);
  write_file_atomically((fs::path(dir) / name).string(), std::string(buf.begin(), buf.end()));
}

}  // namespace

std::vector<Eigen::Matrix3Xf> lip_sequence(const Track& track, const FaceModel& model) {
  std::vector<Eigen::Matrix3Xf> out(track.frames.size());
  Eigen::Matrix3Xf last = lip_loop(model.topology().inner_lip_loop, track.neutral_face(model));
  for (size_t t = 0; t < track.frames.size(); ++t) {
    if (track.frames[t].tracked) last = lip_loop(model.topology().inner_lip_loop, track.face(model, t));
    out[t] = last;
  }
  return out;
}

std::vector<float> lower_lip_signal(const std::vector<Eigen::Matrix3Xf>& lips, const Topology& topo) {
  const auto it = std::find(topo.inner_lip_loop.begin(), topo.inner_lip_loop.end(), topo.lower_lip_centre);
  const Eigen::Index k = it == topo.inner_lip_loop.end() ? 0 : it - topo.inner_lip_loop.begin();
  std::vector<float> y;
  for (const auto& l : lips) y.push_back(l(1, k));
  return y;
}

ReplayResult replay(TrackedClip& source, TrackedClip& target, const std::string& output, const ReplayOptions& o,
                    const FaceModel& model) {
  ReplayResult result;
  result.output = output;
  const Topology& topo = model.topology();
  auto stage = [&](const std::string& name, double fraction) {
    if (o.on_progress) o.on_progress(name, fraction);
  };
  Clock::time_point t0 = Clock::now();
  if (source.track.tracked_count() == 0) throw Error(source.video, "no face found in any frame");
  if (target.track.tracked_count() == 0) throw Error(target.video, "no face found in any frame");
  // Both clips streamed (frame_stream.h): one frame of each held, decoded on
  // a second thread ahead of the pass that uses it. "decode" is the time the
  // passes waited for frames.
  FrameCursor source_frames(source.video, source.track.frames.size());
  FrameCursor target_frames(target.video, target.track.frames.size());
  // Both files opened and their first frames decoded (the target's gives the
  // output's size) on a second thread while this one retimes: the decoders'
  // start took 0.05 s each, with the other core idle, at the start of a 10 s
  // 640×480 replay (and, for the source, again at the first pass's start).
  // Declared after the cursors, so that a throw here waits for it before they go.
  auto opened = std::async(std::launch::async, [&] {
    const cv::Size first = target_frames.at(0).size();
    source_frames.at(0);  // the passes read on from here (the retime map is non-decreasing)
    return first;
  });

  // --- retime (Eq. 6) ----------------------------------------------------------
  t0 = Clock::now();
  stage("retime", 0);
  const std::vector<Eigen::Matrix3Xf> slips = lip_sequence(source.track, model), tlips = lip_sequence(target.track, model);
  // Time is each clip's own: its frames' presentation times (variable rates included).
  const ClipTiming stime = clip_timing(source), ttime = clip_timing(target);
  RetimeOptions ro;
  ro.direction = o.retime;
  ro.source_fps = stime.fps;
  ro.target_fps = ttime.fps;
  ro.source_times_s = stime.times_s;
  ro.target_times_s = ttime.times_s;
  result.retime = retime(slips, tlips, ro);
  std::vector<Pairing> pairs;
  if (o.retime == RetimeDirection::TargetToSource) {
    for (size_t s = 0; s < result.retime.map.size(); ++s) pairs.push_back({static_cast<int>(s), result.retime.map[s]});
  } else {
    for (size_t t = 0; t < result.retime.map.size(); ++t) pairs.push_back({result.retime.map[t], static_cast<int>(t)});
  }
  const Clock::time_point tw = Clock::now();
  const cv::Size size = opened.get();
  double decode_s = seconds_since(tw);
  if ((size.width & 1) || (size.height & 1))
    throw Error(target.video, "odd frame size " + std::to_string(size.width) + "x" + std::to_string(size.height) +
                                  " (H.264 4:2:0 needs even sizes)");
  result.stage_seconds["retime"] = seconds_since(t0);
  // The output has the driving clip's frames at its times: the target's
  // (source->target, off) or the source's (target->source).
  const ClipTiming& out_time = o.retime == RetimeDirection::TargetToSource ? stime : ttime;
  const size_t T = pairs.size();

  // --- mask on the mesh --------------------------------------------------------
  auto tracked = [&](const Pairing& p) {
    return source.track.frames[static_cast<size_t>(p.source)].tracked &&
           target.track.frames[static_cast<size_t>(p.target)].tracked;
  };
  std::vector<uint8_t> mask;
  const bool painted = o.mask.size() > 4 && o.mask.substr(o.mask.size() - 4) == ".png";
  if (painted) {
    // A PNG cut short makes libpng print its own line before failing: the
    // signature and the closing IEND chunk are checked first.
    std::string bytes;
    {
      std::ifstream in(o.mask, std::ios::binary);
      bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    static const std::string kSignature("\x89PNG\r\n\x1a\n", 8), kEnd("IEND\xae\x42\x60\x82", 8);
    if (bytes.compare(0, 8, kSignature) != 0) throw Error(o.mask, "cannot read the painted mask (not a PNG file)");
    if (bytes.size() < 20 || bytes.compare(bytes.size() - 8, 8, kEnd) != 0)
      throw Error(o.mask, "cannot read the painted mask (truncated PNG: no IEND chunk at its end)");
    const cv::Mat png = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, bytes.data()), cv::IMREAD_GRAYSCALE);
    if (png.empty()) throw Error(o.mask, "cannot read the painted mask (PNG)");
    if (png.size() != size)
      throw Error(o.mask, "painted mask is " + std::to_string(png.cols) + "x" + std::to_string(png.rows) +
                              ", the target is " + std::to_string(size.width) + "x" + std::to_string(size.height));
    size_t first = 0;
    while (first < target.track.frames.size() && !target.track.frames[first].tracked) ++first;
    const Track& tt = target.track;
    const AlignedFrame self = align_frame(topo, tt.face(model, first), tt.frames[first].pose,
                                          FrameCursor(target.video, tt.frames.size()).at(first),
                                          tt.frames[first].pose, size);
    mask = painted_mask(topo, png, self.target_xy, self.visible);
    if (std::none_of(mask.begin(), mask.end(), [](uint8_t v) { return v != 0; }))
      throw Error(o.mask, "the painted mask covers none of the target's face (paint the part to replace, non-black)");
  } else {
    mask = region_mask(topo, o.mask);
  }
  const std::vector<int32_t> boundary = mask_boundary(topo, mask);
  std::vector<int32_t> core;
  if (o.mask == "face") {
    for (int32_t v : default_core(model))
      if (mask[static_cast<size_t>(v)]) core.push_back(v);
    // Everything two rings inside the outline too: the seam chooses only in
    // the outer rings, where a different person's face meets the target's
    // head. Measured (facebooth eval --source, descriptor): frames nearer the
    // source 0.55 -> 0.80 (d18 -> vr_4) and 0.71 -> 0.91 (vr_4 -> d10)
    // against the features-only core, flicker and seam visibility unchanged.
    // Above the eyes two rings more: the forehead's and temples' outer rows
    // (the default model's added ones among them) are the seam's to choose,
    // so where the source's hair lies across a forehead corner or a temple
    // the cut passes inside it (the target's own brows are held by the
    // per-frame core below).
    if (o.core_rings > 0) {
      const Eigen::VectorXf mean_face = model.face(model.mean());
      float eye_y = 0;
      for (int l = 36; l <= 47; ++l) eye_y += mean_face(3 * topo.landmarks[static_cast<size_t>(l)] + 1) / 12.0f;
      std::vector<uint8_t> deep(mask.size(), 0);
      for (int32_t v : mask_core(topo, mask, o.core_rings + 2)) deep[static_cast<size_t>(v)] = 1;
      for (int32_t v : mask_core(topo, mask, o.core_rings))
        if (deep[static_cast<size_t>(v)] || mean_face(3 * v + 1) <= eye_y) core.push_back(v);
    }
    std::sort(core.begin(), core.end());
    core.erase(std::unique(core.begin(), core.end()), core.end());
  }
  if (core.empty()) core = mask_core(topo, mask);
  const double scale = cover_scale(topo, source.track.neutral_face(model), target.track.neutral_face(model));
  AlignOptions ao;
  ao.cover_scale = scale;
  auto align_pair = [&](const Pairing& p, const cv::Mat& source_image) {
    const size_t s = static_cast<size_t>(p.source), t = static_cast<size_t>(p.target);
    return align_frame(topo, source.track.face(model, s), source.track.frames[s].pose, source_image,
                       target.track.frames[t].pose, size, ao);
  };
  std::vector<std::pair<int, int>> frame_pairs;
  for (const Pairing& p : pairs) frame_pairs.emplace_back(p.source, p.target);

  // --- align + seam problem (Eq. 5, 7, 8) --------------------------------------
  // One pass over the pairs: align, and keep per vertex the robust colours of
  // the aligned source and of the target (patch medians over valid pixels).
  // From them: the colour transfer's gain field, the seam's colours, and the
  // membrane's seam differences — no frame is kept.
  t0 = Clock::now();
  SeamProblem problem;
  problem.vertex_count = model.vertex_count();
  problem.edges = mesh_edges(topo);
  problem.target_hard = boundary;
  problem.source_hard.assign(T, core);  // one list a frame: the core plus the target's own features
  std::vector<uint8_t> inner = mask;    // where a per-frame core may reach: the mask less the boundary and its one-ring
  {
    std::vector<uint8_t> ring(mask.size(), 0);
    for (int32_t v : boundary) ring[static_cast<size_t>(v)] = 1;
    for (const auto& t : topo.triangles)
      if (ring[static_cast<size_t>(t[0])] == 1 || ring[static_cast<size_t>(t[1])] == 1 || ring[static_cast<size_t>(t[2])] == 1)
        for (int32_t v : t) inner[static_cast<size_t>(v)] = 0;
    for (int32_t v : topo.boundary_loop) inner[static_cast<size_t>(v)] = 0;
  }
  problem.temporal = o.method != BlendMethod::FrameSeam;
  problem.source.resize(T);
  problem.target.resize(T);
  problem.active.resize(T);
  std::vector<GainField> gains(T);
  std::vector<Eigen::Matrix2Xf> xy(T);
  std::vector<std::vector<uint8_t>> visible(T);
  std::vector<std::vector<uint8_t>> trusted(T);  // seam differences the membrane may use (skin in both)
  std::vector<std::vector<uint8_t>> occluded(T);  // the source's face covered from outside (its hair): target side
  const std::vector<uint8_t> skin = skin_vertices(model);
  const std::vector<int32_t> features = default_core(model);  // never taken for an occluder, even dark
  double align_s = 0;
  const bool seam_method = o.method != BlendMethod::Classic;  // the classic swap needs no seam
  std::vector<uint8_t> want_source(T);
  for (size_t k = 0; k < T; ++k) want_source[k] = tracked(pairs[k]) && seam_method;
  std::vector<KeptAligned> kept(T);
  size_t kept_total = 0, kept_frames = 0;
  std::mutex kept_mutex;
  // One frame pair of the pass; frames are independent here, each writes only its own slot k.
  auto align_one = [&](const FramePair& fp, double& align_seconds, GainSolver& fit_gain) {
    const size_t k = fp.k;
    const cv::Mat& timg = fp.target;
    std::vector<uint8_t>& act = problem.active[k];
    act.assign(static_cast<size_t>(problem.vertex_count), 0);
    gains[k].gain.assign(act.size(), cv::Vec3f(1, 1, 1));
    if (tracked(pairs[k]) && seam_method) {
      const Clock::time_point ta = Clock::now();
      const AlignedFrame a = align_pair(pairs[k], fp.source);
      KeptAligned keep = keep_aligned(a);
      {
        std::lock_guard<std::mutex> lock(kept_mutex);
        if (kept_total + kept_bytes(keep) <= o.keep_aligned_bytes) {
          kept_total += kept_bytes(keep);
          ++kept_frames;
          kept[k] = std::move(keep);
        }
      }
      align_seconds += seconds_since(ta);
      const int radius = sample_radius(inter_ocular(target.track.frames[static_cast<size_t>(pairs[k].target)]));
      std::vector<uint8_t> want(act.size());
      for (size_t v = 0; v < act.size(); ++v) want[v] = (mask[v] || skin[v]) && a.visible[v];
      // Both over the same pixels (where the aligned source is valid), so the
      // seam and the membrane compare like with like: a take into itself gives
      // differences of exactly 0, not a patch-edge bias along the outline.
      const cv::Mat valid = valid_source(a, kValidMargin);
      const VertexColours sc = robust_vertex_colours(a.image, valid, a.target_xy, want, radius);
      const VertexColours tc = robust_vertex_colours(timg, valid, a.target_xy, want, radius);
      // A vertex takes part only where the aligned source is valid around it
      // and shows the source's face, not something over it: the seam's hard
      // labels then never put an uncovered vertex, or the source's hair across
      // a forehead corner, on the source side.
      const std::vector<uint8_t> source_skin = skin_like(sc, skin);
      const bool judged = std::find(source_skin.begin(), source_skin.end(), 1) != source_skin.end();
      // The vertices that carry the source's own brows, eyes, nose and mouth
      // in its frame (its landmarks' hull, brows lifted half their distance to
      // the eyes and up to their upper edges read from the frame: dlib
      // under-reads a raised brow, d10's in the shared clips by about that
      // distance): a raised brow is dark and may touch the hair at a forehead
      // corner, but is never taken for hair, and stays the source's. (A blanket
      // lift of one brow-to-eye distance reached the hair across the corners
      // of the default model's taller forehead.)
      const auto& sl = source.track.frames[static_cast<size_t>(pairs[k].source)].landmarks.pt;
      const std::array<cv::Point2f, 10> source_tops = brow_tops(fp.source, sl);
      const std::vector<int32_t> source_features =
          target_feature_core(a.source_xy, a.visible, sl, 0.5f, {source_tops.begin(), source_tops.end()});
      std::vector<int32_t> guarded = features;
      guarded.insert(guarded.end(), source_features.begin(), source_features.end());
      occluded[k] =
          judged ? occluded_from_outside(topo, problem.edges, source_skin, skin, guarded) : std::vector<uint8_t>(act.size(), 0);
      for (size_t v = 0; v < act.size(); ++v) act[v] = mask[v] && a.visible[v] && sc.valid[v] && tc.valid[v];
      if (o.colour == ColourMode::Auto) gains[k] = fit_gain(sc, tc, skin);
      problem.source[k] = sc.colour;
      problem.target[k] = tc.colour;
      trusted[k] = source_skin;
      const std::vector<uint8_t> target_skin = skin_like(tc, skin);
      for (size_t v = 0; v < act.size(); ++v) trusted[k][v] = trusted[k][v] && target_skin[v];
      xy[k] = a.target_xy;
      visible[k] = a.visible;
      if (o.mask == "face") {  // the target's brows, eyes, nose and mouth always under the source's
        std::vector<uint8_t> allowed = inner;
        for (size_t v = 0; v < allowed.size(); ++v) allowed[v] = allowed[v] && act[v];
        const auto& tl = target.track.frames[static_cast<size_t>(pairs[k].target)].landmarks.pt;
        const std::array<cv::Point2f, 10> tops = brow_tops(timg, tl);  // a raised brow dlib under-reads
        const auto extra = target_feature_core(a.target_xy, allowed, tl, 0.5f, {tops.begin(), tops.end()});
        std::vector<int32_t>& c = problem.source_hard[k];
        c.insert(c.end(), extra.begin(), extra.end());
        for (int32_t v : source_features)  // and the source's own features, as above
          if (allowed[static_cast<size_t>(v)]) c.push_back(v);
        std::sort(c.begin(), c.end());
        c.erase(std::unique(c.begin(), c.end()), c.end());
      }
    } else {
      problem.source[k].assign(static_cast<size_t>(problem.vertex_count), cv::Vec3f(0, 0, 0));
      problem.target[k] = problem.source[k];
    }
  };
  {
    // Both cores: this thread and a helper take the pairs from the decoding
    // thread's queue as they come; progress is said from this thread only.
    PairPrefetcher frames(source_frames, target_frames, frame_pairs, want_source);
    std::atomic<size_t> done{0};
    std::atomic<bool> stop{false};
    std::exception_ptr helper_error;
    double helper_s = 0;
    // One colour solver a thread: the mesh's system ordered once, not once a frame.
    const size_t vertex_count = static_cast<size_t>(problem.vertex_count);
    std::thread helper([&] {
      try {
        GainSolver fit_gain(topo, vertex_count);
        FramePair fp;
        while (!stop && frames.next(fp)) {
          align_one(fp, helper_s, fit_gain);
          ++done;
        }
      } catch (...) {
        helper_error = std::current_exception();
      }
    });
    try {
      GainSolver fit_gain(topo, vertex_count);
      FramePair fp;
      for (;;) {
        const Clock::time_point tw = Clock::now();
        if (!frames.next(fp)) break;
        decode_s += seconds_since(tw);
        align_one(fp, align_s, fit_gain);
        stage("align", static_cast<double>(++done) / static_cast<double>(T));
      }
    } catch (...) {
      stop = true;
      helper.join();
      throw;
    }
    helper.join();
    if (helper_error) std::rethrow_exception(helper_error);
    align_s += helper_s;  // summed over both threads
    stage("align", 1);
  }
  // The occluder flags held in time (a majority over ±3 frames), so a vertex
  // at the edge of the source's hair does not toggle the region frame by frame.
  majority_in_time(occluded, 3);
  for (size_t k = 0; k < T; ++k)
    for (size_t v = 0; v < occluded[k].size(); ++v)
      if (occluded[k][v]) problem.active[k][v] = 0;
  if (o.colour == ColourMode::Auto) smooth_gains_in_time(gains, ColourOptions{}.time_sigma);
  for (size_t k = 0; k < T; ++k) problem.source[k] = apply_gain(problem.source[k], gains[k]);
  result.stage_seconds["align"] = align_s;
  t0 = Clock::now();
  SeamLabels labels;
  if (o.method == BlendMethod::MaskSeam) {
    labels = mask_seam(problem);
  } else if (o.method == BlendMethod::Classic) {
    labels.source.assign(T, std::vector<uint8_t>(static_cast<size_t>(problem.vertex_count), 0));
  } else {
    labels = solve_seam(problem);
  }
  result.stage_seconds["seam"] = seconds_since(t0);
  stage("seam", 1);
  // The membrane at the vertices of every frame, smoothed in time on the mesh.
  std::vector<VertexMembrane> membranes(T);
  if (o.method != BlendMethod::Classic) {
    // Frames are independent here: this thread takes the even ones, a helper the odd.
    auto membrane_of = [&](size_t k) {
      if (!tracked(pairs[k])) return;
      BlendInput in;
      in.topology = &topo;
      in.xy = xy[k];
      in.visible = visible[k];
      in.source_label = labels.source[k];
      BlendOptions bo;
      bo.membrane = o.membrane;
      in.seam_difference = seam_differences(problem.target[k], problem.source[k], o.membrane);
      in.seam_trusted = trusted[k];
      membranes[k] = vertex_membrane(in, bo);
    };
    std::exception_ptr helper_error;
    std::thread helper([&] {
      try {
        for (size_t k = 1; k < T; k += 2) membrane_of(k);
      } catch (...) {
        helper_error = std::current_exception();
      }
    });
    try {
      for (size_t k = 0; k < T; k += 2) membrane_of(k);
    } catch (...) {
      helper.join();
      throw;
    }
    helper.join();
    if (helper_error) std::rethrow_exception(helper_error);
    smooth_membrane_in_time(membranes, kMembraneSigma);
  }
  if (o.method != BlendMethod::Classic) {
    result.metrics["seam_colour_difference"] = seam_colour_difference(problem, labels);
    result.metrics["label_change_rate"] = label_change_rate(problem, labels);
    result.metrics["lambda"] = labels.lambda;
  }

  // --- blend + encode ----------------------------------------------------------
  VideoWriterOptions vo;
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
      const double first = from_target ? (follows_target ? 0.0 : ttime.times_s[static_cast<size_t>(pairs[0].target)])
                                       : (follows_target ? stime.times_s[static_cast<size_t>(pairs[0].source)] : 0.0);
      vo.audio_offset_s = info.start_s + first;
    }
  }
  if (!o.debug_dir.empty()) {
    std::error_code ec;
    fs::create_directories(o.debug_dir, ec);
    if (ec) throw Error(o.debug_dir, "cannot create the debug folder (" + ec.message() + ")");
    write_png(o.debug_dir, "retime.png",
              retime_plot(lower_lip_signal(slips, topo), lower_lip_signal(tlips, topo), result.retime));
  }
  const bool self = fs::weakly_canonical(source.video) == fs::weakly_canonical(target.video);
  const int flicker_step = 2;  // flicker on half-size frames: a quarter of the optical-flow cost
  FlickerMeter flicker;         // streamed: no output frame is kept; only when asked for (an optical flow a frame)
  std::vector<uint8_t> blend_source(T);
  auto debug_drawn = [&](size_t k) {
    return !o.debug_dir.empty() &&
           (o.debug_frames.empty() ? k % std::max<size_t>(1, T / 6) == 0
                                   : std::find(o.debug_frames.begin(), o.debug_frames.end(), static_cast<int>(k)) !=
                                         o.debug_frames.end());
  };
  // The source frame is decoded again where the alignment was not kept, and for a debug frame (seam_source_N.png).
  for (size_t k = 0; k < T; ++k)
    blend_source[k] = tracked(pairs[k]) && (!seam_method || kept[k].empty() || debug_drawn(k));
  // Only frames past the kept alignments' budget (and the classic swap) need their source frame again.
  double psnr_sum = 0;
  int psnr_n = 0;
  int64_t uncovered = 0;  // composited pixels the aligned source did not cover: must stay 0
  double blend_s = 0, encode_s = 0, flicker_s = 0;
  // The last frame composited, for a target frame that repeats it (decided
  // in output order, where the frames are written).
  cv::Mat held_target, held_out, held_region;
  int64_t held = 0;
  auto face_box = [&](size_t t) {
    const cv::Rect r = cv::boundingRect(std::vector<cv::Point2f>(target.track.frames[t].landmarks.pt.begin(),
                                                                 target.track.frames[t].landmarks.pt.end()));
    const int pad = std::max(r.width, r.height) / 5;
    return cv::Rect(r.x - pad, r.y - pad, r.width + 2 * pad, r.height + 2 * pad);
  };
  Progress progress("blend " + output, static_cast<int64_t>(T), o.quiet);
  {
    VideoWriter writer(output, size.width, size.height, vo);
    // Decoding on its own thread, the encoder on GStreamer's; this thread and a
    // helper align (what was not kept) and blend, frames taken as they come;
    // this thread measures and writes them in order (at most kBlendWindow
    // frames apart), so the figures and the file are as one thread makes them.
    PairPrefetcher blend_frames(source_frames, target_frames, frame_pairs, blend_source);
    struct Blended {
      cv::Mat out, target, region;
      int64_t uncovered = 0;
      double align_s = 0, blend_s = 0;
    };
    auto blend_one = [&](const FramePair& fp) {
      const size_t k = fp.k;
      Blended r;
      const cv::Mat& timg = fp.target;
      cv::Mat out = timg;
      cv::Mat region = cv::Mat::zeros(size, CV_8U);
      const Clock::time_point tb = Clock::now();
      if (tracked(pairs[k])) {
        if (o.method == BlendMethod::Classic) {
          const auto& sl = source.track.frames[static_cast<size_t>(pairs[k].source)].landmarks.pt;
          const auto& tl = target.track.frames[static_cast<size_t>(pairs[k].target)].landmarks.pt;
          out = classic_swap(fp.source, sl, timg, tl);
          region = landmark_hull_mask(size, tl);
        } else {
          const Clock::time_point ta = Clock::now();
          // (a debug frame is aligned again: a kept alignment has no source_xy for seam_source_N.png)
          AlignedFrame a = kept[k].empty() || debug_drawn(k) ? align_pair(pairs[k], fp.source)
                                                 : restore_aligned(kept[k], size, xy[k], visible[k]);
          kept[k] = KeptAligned{};  // used once
          const double da = seconds_since(ta);
          r.align_s += da;
          r.blend_s -= da;
          if (o.colour == ColourMode::Auto) apply_gain_in_place(a.image, a.coverage, topo, a.target_xy, gains[k]);
          BlendInput in;
          in.topology = &topo;
          in.xy = a.target_xy;
          in.visible = a.visible;
          in.source_label = labels.source[k];
          in.aligned_source = a.image;
          in.target = timg;
          in.valid = valid_source(a, kValidMargin);
          in.vertex_membrane = membranes[k].r;
          BlendOptions bo;  // the feather grows with the face: a residual step is spread, not shown
          bo.membrane = o.membrane;
          bo.feather_px = static_cast<float>(
              std::clamp(0.06 * inter_ocular(target.track.frames[static_cast<size_t>(pairs[k].target)]), 2.0, 10.0));
          BlendOutput b = blend_frame(in, bo);
          out = b.image;
          region = b.region;
          r.uncovered = cv::countNonZero(region & (a.coverage == 0));
          if (debug_drawn(k)) {
            const std::string n = std::to_string(k);
            write_png(o.debug_dir, "seam_" + n + ".png",
                      draw_seam(timg, topo, a.target_xy, problem.active[k], labels.source[k], problem.source_hard[k]));
            write_png(o.debug_dir, "aligned_" + n + ".png", preview_frame(timg, a, topo, mask, true));
            write_png(o.debug_dir, "pasted_" + n + ".png", preview_frame(timg, a, topo, mask, false));
            {  // the same seam over the source frame (its vertices where the texture was read), with its landmarks
              const size_t sk = static_cast<size_t>(pairs[k].source);
              cv::Mat s = draw_seam(fp.source, topo, a.source_xy, problem.active[k], labels.source[k],
                                    problem.source_hard[k]);
              for (const cv::Point2f& p : source.track.frames[sk].landmarks.pt)
                cv::circle(s, p, 2, cv::Scalar(255, 255, 0), cv::FILLED, cv::LINE_AA);
              write_png(o.debug_dir, "seam_source_" + n + ".png", s);
            }
            write_png(o.debug_dir, "membrane_" + n + ".png", draw_membrane(b));
            {  // where the aligned source is valid (white), what the composite used (green)
              cv::Mat v;
              cv::cvtColor(in.valid, v, cv::COLOR_GRAY2BGR);
              v.setTo(cv::Scalar(0, 200, 0), b.region);
              write_png(o.debug_dir, "valid_" + n + ".png", v);
            }
            if (o.colour == ColourMode::Auto)
              write_png(o.debug_dir, "colour_" + n + ".png", draw_gain(timg, topo, a.target_xy, gains[k], skin));
            write_png(o.debug_dir, "result_" + n + ".png", out);
          }
        }
      }
      r.blend_s += seconds_since(tb);
      r.out = out;
      r.target = timg;
      r.region = region;
      return r;
    };
    constexpr size_t kBlendWindow = 6;
    std::mutex done_mutex;
    std::condition_variable done_changed;
    std::map<size_t, Blended> done;  // blended, not yet written
    size_t next_write = 0;
    bool stop = false;
    std::exception_ptr helper_error;
    auto write_one = [&](size_t k, Blended& b) {
      align_s += b.align_s;
      blend_s += b.blend_s;
      const Clock::time_point th = Clock::now();
      const size_t tk = static_cast<size_t>(pairs[k].target);
      const bool hold = o.hold_repeated_frames && o.method != BlendMethod::Classic && tracked(pairs[k]) &&
                        !held_target.empty() && repeats_frame(b.target, held_target, face_box(tk));
      if (hold) {  // the film stands still here: so does the face (background: this frame's own)
        b.out = b.target.clone();
        held_out.copyTo(b.out, held_region);
        b.region = held_region;
        ++held;
      } else {
        uncovered += b.uncovered;
      }
      if (tracked(pairs[k])) {
        if (self) {
          psnr_sum += psnr_inside(b.out, b.target, b.region);
          ++psnr_n;
        }
        if (!hold && o.method != BlendMethod::Classic) {
          // Shared, not copied: nothing writes into a decoded frame or a
          // blended one after this (a held frame is composited into a clone).
          held_target = b.target;
          held_out = b.out;
          held_region = b.region;
        }
      } else {
        held_target.release();
      }
      blend_s += seconds_since(th);
      if (o.flicker) {
        const Clock::time_point tf = Clock::now();
        cv::Mat so, st, sm;
        cv::resize(b.out, so, size / flicker_step, 0, 0, cv::INTER_AREA);
        cv::resize(b.target, st, size / flicker_step, 0, 0, cv::INTER_AREA);
        cv::resize(b.region, sm, size / flicker_step, 0, 0, cv::INTER_NEAREST);
        flicker.add(st, {so}, sm);
        flicker_s += seconds_since(tf);
      }
      const Clock::time_point te = Clock::now();
      if (out_time.variable) writer.write(b.out, out_time.pts_us[k]);
      else writer.write(b.out);
      encode_s += seconds_since(te);
      progress.advance();
      stage("blend", static_cast<double>(k + 1) / static_cast<double>(T));
    };
    // Writes every frame ready in order; with `wait`, until frame `until` is written.
    auto write_ready = [&](size_t until, bool wait) {
      for (;;) {
        Blended b;
        {
          std::unique_lock<std::mutex> lock(done_mutex);
          if (next_write >= until) return;
          if (wait)
            done_changed.wait(lock, [&] { return done.count(next_write) || helper_error || stop; });
          if (helper_error) std::rethrow_exception(helper_error);
          const auto it = done.find(next_write);
          if (it == done.end()) return;
          b = std::move(it->second);
          done.erase(it);
        }
        write_one(next_write, b);
        {
          std::lock_guard<std::mutex> lock(done_mutex);
          ++next_write;
        }
        done_changed.notify_all();
      }
    };
    std::thread helper([&] {
      try {
        FramePair fp;
        for (;;) {
          {
            std::lock_guard<std::mutex> lock(done_mutex);
            if (stop) return;
          }
          if (!blend_frames.next(fp)) return;
          Blended b = blend_one(fp);
          std::unique_lock<std::mutex> lock(done_mutex);
          done_changed.wait(lock, [&] { return stop || fp.k < next_write + kBlendWindow; });
          if (stop) return;
          done.emplace(fp.k, std::move(b));
          lock.unlock();
          done_changed.notify_all();
        }
      } catch (...) {
        std::lock_guard<std::mutex> lock(done_mutex);
        helper_error = std::current_exception();
      }
      done_changed.notify_all();
    });
    try {
      FramePair fp;
      for (;;) {
        const Clock::time_point tw = Clock::now();
        if (!blend_frames.next(fp)) break;
        decode_s += seconds_since(tw);
        Blended b = blend_one(fp);
        {
          std::lock_guard<std::mutex> lock(done_mutex);
          done.emplace(fp.k, std::move(b));
        }
        write_ready(T, false);
      }
      write_ready(T, true);
    } catch (...) {
      {
        std::lock_guard<std::mutex> lock(done_mutex);
        stop = true;
      }
      done_changed.notify_all();
      helper.join();
      throw;
    }
    helper.join();
    const Clock::time_point te = Clock::now();
    result.frames = writer.finish(out_time.end_us);
    encode_s += seconds_since(te);
  }
  progress.finish();
  result.stage_seconds["align"] = align_s;
  result.stage_seconds["blend"] = blend_s;
  result.stage_seconds["encode"] = encode_s;
  result.stage_seconds["decode"] = decode_s;
  if (o.flicker) result.stage_seconds["flicker"] = flicker_s;
  if (o.flicker && flicker.frames() >= 2) {
    try {
      result.metrics["flicker"] = flicker.flicker();
    } catch (const Error&) {
      // A perfectly still target has no flicker scale; leave the metric out.
    }
  }
  // Identical pixels give +inf; JSON has no infinity, and 100 dB is "exact" for 8 bits.
  if (psnr_n) result.metrics["psnr_face"] = std::min(100.0, psnr_sum / psnr_n);
  result.metrics["cover_scale"] = scale;
  if (o.method != BlendMethod::Classic) result.metrics["uncovered_composited"] = static_cast<double>(uncovered);
  if (o.method != BlendMethod::Classic) result.metrics["held_frames"] = static_cast<double>(held);
  if (seam_method) {  // how much of the first pass's alignment the blend pass reused (keep_aligned_bytes)
    result.metrics["kept_aligned_frames"] = static_cast<double>(kept_frames);
    result.metrics["kept_aligned_mb"] = static_cast<double>(kept_total) / (1 << 20);
  }
  return result;
}

}  // namespace facebooth
