// Align pass (stages.h): each frame pair aligned (Eq. 5) and sampled at the
// vertices — the robust colours of the aligned source and of the target, the
// source's occluders, the frame's own features, the colour gains.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>

#include <opencv2/imgproc.hpp>

#include "pipeline/replay/stages.h"
#include "pipeline/replay/two_threads.h"

namespace facebooth {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

double inter_ocular(const FaceState& f) {
  cv::Point2f r(0, 0), l(0, 0);
  for (int i = 36; i < 42; ++i) r += f.landmarks.pt[static_cast<size_t>(i)];
  for (int i = 42; i < 48; ++i) l += f.landmarks.pt[static_cast<size_t>(i)];
  return cv::norm((r - l) * (1.0f / 6.0f));
}

PairAligner::PairAligner(const TrackedClip& source, const TrackedClip& target, const FaceModel& model, cv::Size size)
    : source_(source), target_(target), model_(model), size_(size) {
  options_.cover_scale =
      facebooth::cover_scale(model.topology(), source.track.neutral_face(model), target.track.neutral_face(model));
}

AlignedFrame PairAligner::align(const Pairing& p, const cv::Mat& source_image) const {
  const size_t s = static_cast<size_t>(p.source), t = static_cast<size_t>(p.target);
  AlignedFrame a = align_frame(model_.topology(), source_.track.face(model_, s), source_.track.frames[s].pose,
                               source_image, target_.track.frames[t].pose, size_, options_);
  show_folded_vertices(model_.topology(), a);
  return a;
}

// --- one frame pair ----------------------------------------------------------

VertexSampler::VertexSampler(const TrackedClip& source, const TrackedClip& target, const FaceModel& model,
                             const FaceRegion& region, const PairAligner& aligner, ColourMode colour,
                             const ParseModels* parse)
    : source_(source),
      target_(target),
      model_(model),
      region_(region),
      aligner_(aligner),
      colour_(colour),
      parse_(parse),
      skin_(skin_vertices(model)),
      features_(default_core(model)),
      edges_(mesh_edges(model.topology())) {}

FrameSamples VertexSampler::unsampled() const {
  FrameSamples s;
  const size_t n = static_cast<size_t>(model_.vertex_count());
  s.source.assign(n, cv::Vec3f(0, 0, 0));
  s.target = s.source;
  s.active.assign(n, 0);
  s.source_hard = region_.core;
  s.gain.gain.assign(n, cv::Vec3f(1, 1, 1));
  return s;
}

// The core plus this frame's features: the target's brows, eyes, nose and
// mouth always under the source's, and the source's own features, where the
// region lets a frame's features reach.
std::vector<int32_t> VertexSampler::frame_core(const FrameSamples& s, const Pairing& p, const cv::Mat& target_image,
                                               const std::vector<int32_t>& source_features) const {
  std::vector<int32_t> c = region_.core;
  std::vector<uint8_t> allowed = region_.inner;
  for (size_t v = 0; v < allowed.size(); ++v) allowed[v] = allowed[v] && s.active[v];
  const auto& tl = target_.track.frames[static_cast<size_t>(p.target)].landmarks.pt;
  const std::array<cv::Point2f, 10> tops = brow_tops(target_image, tl);  // a raised brow dlib under-reads
  const auto extra = target_feature_core(s.xy, allowed, tl, 0.5f, {tops.begin(), tops.end()});
  c.insert(c.end(), extra.begin(), extra.end());
  for (int32_t v : source_features)
    if (allowed[static_cast<size_t>(v)]) c.push_back(v);
  std::sort(c.begin(), c.end());
  c.erase(std::unique(c.begin(), c.end()), c.end());
  return c;
}

FrameSamples VertexSampler::sample(const Pairing& p, const FramePair& fp, GainSolver& fit_gain, AlignedFrame& a,
                                   double& align_seconds) const {
  FrameSamples s = unsampled();
  const Topology& topo = model_.topology();
  const std::vector<uint8_t>& mask = region_.mask;
  const Clock::time_point ta = Clock::now();
  a = aligner_.align(p, fp.source);
  align_seconds += seconds_since(ta);
  // The source's parse, in its own colours. Its hair that hangs down a
  // cheek is painted over from the skin around it (on a copy: `a` is kept
  // as aligned, and the blend pass paints it the same way) before anything
  // reads the aligned source: the seam then runs as if the cheek were bare.
  FaceParse source_parse;
  cv::Mat strands, image = a.image;
  if (parse_) source_parse = parse_aligned_source(*parse_, topo, a);
  if (source_parse.valid) {
    strands = hanging_strands(source_parse, eye_line(topo, a.target_xy));
    // A copy only where some strand lies on the drawn face (hair outside
    // it, below the eyes, is in `strands` on nearly every frame).
    const cv::Rect on_face = cv::boundingRect(strands) & a.box & cv::Rect(0, 0, strands.cols, strands.rows);
    if (on_face.area() > 0 && cv::countNonZero(strands(on_face) & a.coverage(on_face)) > 0) {
      image = a.image.clone();
      s.filled = fill_strands(image, source_parse, strands, a.coverage) > 0;
    }
  }
  const int radius = sample_radius(inter_ocular(target_.track.frames[static_cast<size_t>(p.target)]));
  std::vector<uint8_t> want(s.active.size());
  for (size_t v = 0; v < want.size(); ++v) want[v] = (mask[v] || skin_[v]) && a.visible[v];
  // Both over the same pixels (where the aligned source is valid), so the
  // seam and the membrane compare like with like: a take into itself gives
  // differences of exactly 0, not a patch-edge bias along the outline.
  const cv::Mat valid = valid_source(a, kValidMargin);
  const VertexColours sc = robust_vertex_colours(image, valid, a.target_xy, want, radius);
  const VertexColours tc = robust_vertex_colours(fp.target, valid, a.target_xy, want, radius);
  // A vertex takes part only where the aligned source is valid around it
  // and shows the source's face, not something over it: the seam's hard
  // labels then never put an uncovered vertex, or the source's hair across
  // a forehead corner, on the source side.
  const std::vector<uint8_t> source_skin = skin_like(sc, skin_);
  const bool judged = std::find(source_skin.begin(), source_skin.end(), 1) != source_skin.end();
  // The vertices that carry the source's own brows, eyes, nose and mouth in
  // its frame (its landmarks' hull, brows lifted half their distance to the
  // eyes and up to their upper edges read from the frame: dlib under-reads a
  // raised brow, d10's in the shared clips by about that distance): a raised
  // brow is dark and may touch the hair at a forehead corner, but is never
  // taken for hair, and stays the source's. (A blanket lift of one
  // brow-to-eye distance reached the hair across the corners of the default
  // model's taller forehead.)
  const auto& sl = source_.track.frames[static_cast<size_t>(p.source)].landmarks.pt;
  const std::array<cv::Point2f, 10> source_tops = brow_tops(fp.source, sl);
  const std::vector<int32_t> source_features =
      target_feature_core(a.source_xy, a.visible, sl, 0.5f, {source_tops.begin(), source_tops.end()});
  std::vector<int32_t> guarded = features_;
  guarded.insert(guarded.end(), source_features.begin(), source_features.end());
  // The source's parse, when there is one, sees its brows where they are
  // (a raised brow lies above the landmarks' and the mesh's): those vertices
  // are guarded too, so a brow's tail that touches the temple's hair is not
  // taken for hair from outside.
  // The same vertices and their ring join the frame's source core: the seam
  // runs above the brow, not across it, even where it ran lower a moment
  // ago (the cut's edges in time hold it).
  std::vector<int32_t> core_features = source_features;
  if (source_parse.valid) {
    std::vector<uint8_t> brow(source_parse.vertex_labels.size(), 0);
    for (size_t v = 0; v < brow.size(); ++v)
      if (static_cast<FacePart>(source_parse.vertex_labels[v]) == FacePart::Brows) {
        brow[v] = 1;
        guarded.push_back(static_cast<int32_t>(v));
      }
    std::vector<uint8_t> ring = brow;
    for (const auto& e : edges_) {
      if (brow[static_cast<size_t>(e[0])]) ring[static_cast<size_t>(e[1])] = 1;
      if (brow[static_cast<size_t>(e[1])]) ring[static_cast<size_t>(e[0])] = 1;
    }
    for (size_t v = 0; v < ring.size(); ++v)
      if (ring[v] && a.visible[v]) core_features.push_back(static_cast<int32_t>(v));
  }
  s.occluded = judged ? occluded_from_outside(topo, edges_, source_skin, skin_, guarded)
                      : std::vector<uint8_t>(s.active.size(), 0);
  if (source_parse.valid) add_foreign(s, a, source_parse, guarded, strands);
  for (size_t v = 0; v < s.active.size(); ++v) s.active[v] = mask[v] && a.visible[v] && sc.valid[v] && tc.valid[v];
  if (colour_ == ColourMode::Auto) s.gain = fit_gain(sc, tc, skin_);
  s.source = sc.colour;
  s.target = tc.colour;
  s.trusted = source_skin;
  const std::vector<uint8_t> target_skin = skin_like(tc, skin_);
  for (size_t v = 0; v < s.trusted.size(); ++v) s.trusted[v] = s.trusted[v] && target_skin[v];
  // A seam difference where the source's parse sees anything but skin (a
  // brow's tail at the temple, a strand) would spread over the membrane and
  // wash the brow out: not trusted.
  if (source_parse.valid)
    for (size_t v = 0; v < s.trusted.size(); ++v)
      s.trusted[v] = s.trusted[v] && static_cast<FacePart>(source_parse.vertex_labels[v]) == FacePart::Skin;
  // Nor where the target's colour is its hair's: a pale fringe over the
  // forehead passes for skin by lightness and chroma, and its difference
  // to the new skin tinted the face it hangs over (the patch between the
  // brows under lwbsza's fringe came out green-white).
  if (parse_) {
    const std::vector<uint8_t> target_skin_coloured = skin_coloured(parse_->target, tc.colour);
    for (size_t v = 0; v < s.trusted.size(); ++v) s.trusted[v] = s.trusted[v] && target_skin_coloured[v];
  }
  s.xy = a.target_xy;
  s.visible = a.visible;
  if (region_.frame_features) s.source_hard = frame_core(s, p, fp.target, core_features);
  return s;
}

// What the source's parse calls hair, an occluder or background at a vertex
// takes no part in the seam, as an occluder from outside does (its own
// brows, eyes, nose and mouth excepted: a parse never takes those away).
void VertexSampler::add_foreign(FrameSamples& s, const AlignedFrame& a, const FaceParse& p,
                                const std::vector<int32_t>& guarded, const cv::Mat& strands) const {
  std::vector<uint8_t> kept(s.occluded.size(), 0);
  for (int32_t v : guarded) kept[static_cast<size_t>(v)] = 1;
  const EyeLine eyes = eye_line(model_.topology(), a.target_xy);
  const std::vector<uint8_t> foreign = foreign_vertices(p, eyes, foreign_mask(p, eyes, strands), a.target_xy);
  for (size_t v = 0; v < s.occluded.size(); ++v) {
    if (!kept[v] && a.visible[v] && foreign[v] && region_.mask[v]) {
      s.occluded[v] = 1;
      ++s.foreign;
    }
  }
}

// --- the align pass ----------------------------------------------------------

VertexSamples sample_vertices(const VertexSampler& sampler, const RetimedPairs& rp, FrameCursor& source_frames,
                              FrameCursor& target_frames, const std::vector<uint8_t>& want, size_t keep_bytes,
                              const std::function<void(double)>& on_progress) {
  const size_t T = rp.pairs.size();
  VertexSamples out;
  out.frames.resize(T);
  out.kept.resize(T);
  std::mutex kept_mutex;
  // One frame pair; each writes only its own slot k.
  auto sample_one = [&](const FramePair& fp, double& align_seconds, GainSolver& fit_gain) {
    if (!want[fp.k]) {
      out.frames[fp.k] = sampler.unsampled();
      return;
    }
    AlignedFrame a;
    out.frames[fp.k] = sampler.sample(rp.pairs[fp.k], fp, fit_gain, a, align_seconds);
    const Clock::time_point tk = Clock::now();
    KeptAligned keep = keep_aligned(a);
    {
      std::lock_guard<std::mutex> lock(kept_mutex);
      if (out.kept_bytes + keep.bytes() <= keep_bytes) {
        out.kept_bytes += keep.bytes();
        ++out.kept_frames;
        out.kept[fp.k] = std::move(keep);
      }
    }
    align_seconds += seconds_since(tk);
  };
  // Both cores: this thread and a helper take the pairs from the decoding
  // thread's queue as they come; progress is said from this thread only.
  PairPrefetcher frames(source_frames, target_frames, rp.frame_pairs(), want);
  std::atomic<size_t> done{0};
  std::atomic<bool> stop{false};
  double helper_s = 0;
  // One colour solver a thread: the mesh's system ordered once, not once a frame.
  const Topology& topo = sampler.topology();
  on_two_threads(
      [&] {
        GainSolver fit_gain(topo, sampler.vertex_count());
        FramePair fp;
        while (!stop && frames.next(fp)) {
          sample_one(fp, helper_s, fit_gain);
          ++done;
        }
      },
      [&] {
        GainSolver fit_gain(topo, sampler.vertex_count());
        FramePair fp;
        for (;;) {
          const Clock::time_point tw = Clock::now();
          if (!frames.next(fp)) break;
          out.decode_wait_seconds += seconds_since(tw);
          sample_one(fp, out.align_seconds, fit_gain);
          on_progress(static_cast<double>(++done) / static_cast<double>(T));
        }
      },
      [&] { stop = true; });
  out.align_seconds += helper_s;  // summed over both threads
  on_progress(1);
  return out;
}

}  // namespace facebooth
