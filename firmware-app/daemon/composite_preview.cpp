// faceboothd: the kiosk's live composite preview (composite_preview.h).
#include "firmware-app/daemon/composite_preview.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <optional>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "pipeline/align/align.h"
#include "pipeline/blend/blend.h"
#include "pipeline/colour/colour.h"
#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/parse/parse.h"
#include "pipeline/quality/quality.h"
#include "pipeline/replay/replay.h"
#include "pipeline/seam/seam.h"

namespace facebooth::daemon {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Distance between the eye centres (iBUG 68: 36–41 and 42–47), pixels.
double eye_distance(const Landmarks68& lm) {
  cv::Point2f l(0, 0), r(0, 0);
  for (int i = 0; i < 6; ++i) {
    l += lm.pt[static_cast<size_t>(36 + i)];
    r += lm.pt[static_cast<size_t>(42 + i)];
  }
  const cv::Point2f d = (r - l) * (1.0f / 6.0f);
  return std::hypot(d.x, d.y);
}

constexpr int kRefitEvery = 4;       // composites per colour fit
constexpr int kMaxSampleRadius = 2;  // 5×5 patches for the fit (replay: up to 13×13)
constexpr int kValidMargin = 2;  // px of coverage not composited (align.h valid_source), as replay does
// The parse, as replay's parse stage: a clip's model from 8 of its first 90
// tracked frames; hair and hands are areas (32 px an eye distance), a
// target's rims a few pixels wide (64 when it wears glasses).
constexpr int kTargetModelFrames = 8;
constexpr size_t kTargetModelSpan = 90;
constexpr double kParsePxPerIod = 32, kGlassesPxPerIod = 64;
// The visitor's model: every 2nd of their first tracked composites, 5 of
// them (~0.5 s at 20 composites a second): their colours under this light.
constexpr int kVisitorModelFrames = 5, kVisitorModelEvery = 2;

// What of a target frame can come back in front of the new face
// (stays_in_front) and its brows (overlay_target_brows: where the visitor's
// lie under a fringe), its labels cropped to their box: the overlays and
// rim_labels read nothing else, so the frame's whole parse is not kept.
struct FrontParts {
  cv::Rect box;    // frame pixels; empty: nothing in front (or no face)
  cv::Mat labels;  // CV_8U FacePart values within box, Background where not in front
};

FrontParts front_parts(const FaceParse& p) {
  FrontParts f;
  if (!p.valid) return f;
  cv::Mat labels = p.labels.clone();
  labels.setTo(static_cast<uint8_t>(FacePart::Background),
               labels_where(labels, [](FacePart q) { return !stays_in_front(q) && q != FacePart::Brows; }));
  f.box = cv::boundingRect(labels);
  if (f.box.area() > 0) f.labels = labels(f.box).clone();
  return f;
}

}  // namespace

struct CompositePreview::Impl {
  const FaceModel& model;
  std::string mask_name;
  std::vector<uint8_t> mask, boundary, skin;

  // The target, per frame what compose() reuses.
  std::string dir;
  std::vector<cv::Mat> frames;
  std::vector<FaceState> states;
  std::vector<double> iod;
  Eigen::VectorXf target_neutral;

  // The parse (composite_preview.h): per kept target frame its front parts;
  // the visitor's model once made from their first tracked composites.
  bool parse = true;
  std::vector<FrontParts> front;
  std::vector<int32_t> core;  // default_core: foreign vertices here stay the source's
  std::vector<FaceInput> visitor_seeds;
  int visitor_tracked = 0;
  std::optional<FaceParser> visitor;
  cv::Mat labels_buffer;  // frame-sized, Background but for the front parts of the frame being composed
  cv::Rect labels_written;  // where labels_buffer may hold some

  GainField gain;  // the last colour fit, and how many composites ago
  int gain_age = 0;
  // The cover scale for the last identity seen.
  Eigen::VectorXf scale_identity;
  double scale = 1;

  Impl(const FaceModel& m, std::string mask_spec, bool use_parse)
      : model(m), mask_name(std::move(mask_spec)), parse(use_parse), core(default_core(m)) {
    try {
      mask = region_mask(model.topology(), mask_name);
    } catch (const Error&) {  // a painted mask belongs to one target's first frame: the preview uses the face
      mask_name = "face";
      mask = region_mask(model.topology(), mask_name);
    }
    skin = skin_vertices(model);
    boundary.assign(mask.size(), 0);
    for (int32_t v : mask_boundary(model.topology(), mask)) boundary[static_cast<size_t>(v)] = 1;
  }

  void load(const std::string& folder, int max_frames) {
    // The folder's track (checked against the model) and its own copy of the clip, as load_target reads them.
    const Track track = Track::load((fs::path(folder) / "target.json").string(), &model);
    const std::string copy = prepared_clip_path(folder, track.video);
    const std::string video = fs::exists(copy) ? copy : track.video;
    std::vector<cv::Mat> f;
    VideoReader reader(video);
    Frame fr;
    const size_t keep = std::min(track.frames.size(), static_cast<size_t>(std::max(1, max_frames)));
    while (f.size() < keep && reader.read(fr)) f.push_back(fr.image);
    if (f.empty()) throw Error(folder, "the target clip " + video + " has no frames");
    states.assign(track.frames.begin(), track.frames.begin() + static_cast<std::ptrdiff_t>(f.size()));
    iod.resize(f.size());
    for (size_t j = 0; j < f.size(); ++j) iod[j] = states[j].tracked ? eye_distance(states[j].landmarks) : 0;
    target_neutral = track.neutral_face(model);
    front = target_front(track, f);
    frames = std::move(f);
    dir = folder;
    scale_identity.resize(0);
    gain = GainField();
  }

  // The target's parse model from its kept frames, then each kept frame
  // parsed once, in order, and only its front parts kept.
  std::vector<FrontParts> target_front(const Track& track, const std::vector<cv::Mat>& f) const {
    std::vector<FrontParts> out(f.size());
    if (!parse) return out;
    std::vector<size_t> tracked;
    for (size_t t = 0; t < f.size(); ++t)
      if (track.frames[t].tracked) tracked.push_back(t);
    if (tracked.empty()) return out;
    auto input = [&](size_t t) {
      FaceInput in;
      in.image = f[t];
      in.xy = track.vertices_2d(model, t);
      in.landmarks = track.frames[t].landmarks.pt;
      return in;
    };
    const size_t span = std::min(tracked.size(), kTargetModelSpan);
    const size_t n = std::min<size_t>(kTargetModelFrames, span);
    std::vector<FaceInput> seeds;
    for (size_t i = 0; i < n; ++i) seeds.push_back(input(tracked[i * span / n]));
    ParseOptions po;
    po.pixels_per_iod = kParsePxPerIod;
    ParseModel pm = build_parse_model(seeds, &model.topology(), po);
    if (pm.glasses) {
      po.pixels_per_iod = kGlassesPxPerIod;
      pm = build_parse_model(seeds, &model.topology(), po);
    }
    FaceParser parser(std::move(pm), &model.topology(), po);
    for (size_t t = 0; t < f.size(); ++t) {
      if (!track.frames[t].tracked) {
        parser.reset();
        continue;
      }
      out[t] = front_parts(parser.parse(input(t)));
    }
    return out;
  }

  void forget_visitor() {
    visitor.reset();
    visitor_seeds.clear();
    visitor_tracked = 0;
  }

  // A tracked camera frame towards the visitor's model; the model is made
  // when enough are in (one composite pays its build).
  void seed_visitor(const cv::Mat& source, const FaceState& state, const AlignedFrame& a) {
    if (visitor || visitor_tracked++ % kVisitorModelEvery != 0) return;
    FaceInput in;
    in.image = source.clone();  // the camera's frame is the caller's
    in.xy = a.source_xy;
    in.landmarks = state.landmarks.pt;
    visitor_seeds.push_back(std::move(in));
    if (static_cast<int>(visitor_seeds.size()) < kVisitorModelFrames) return;
    ParseOptions po;
    po.pixels_per_iod = kParsePxPerIod;
    visitor.emplace(build_parse_model(visitor_seeds, &model.topology(), po), &model.topology(), po);
    visitor_seeds.clear();
  }

  // Target frame j's front parts inside `within` (the composite's region is
  // 0 outside it) as a frame-sized parse: what overlay_target_front and
  // rim_labels read. They see only the region and what lies in it, so the
  // parts outside `within` (his hair above, her shoulders) are left out:
  // the overlay's cost is the region's box, not the hair's.
  FaceParse front_parse(size_t j, cv::Size size, const cv::Rect& within) {
    if (labels_buffer.size() != size) {
      labels_buffer = cv::Mat::zeros(size, CV_8U);
      labels_written = cv::Rect();
    }
    labels_buffer(labels_written).setTo(0);
    FaceParse p;
    p.box = front[j].box & within;
    p.valid = true;
    if (p.box.area() > 0) front[j].labels(p.box - front[j].box.tl()).copyTo(labels_buffer(p.box));
    labels_written = p.box;
    p.labels = labels_buffer;
    return p;
  }

  cv::Mat compose(const cv::Mat& source, const FaceState& state, const Eigen::VectorXf& identity, int64_t index,
                  CompositeTiming* timing, CompositeFaults* faults) {
    if (faults) *faults = CompositeFaults();
    if (frames.empty()) throw Error("composite preview: no target set");
    const size_t j = static_cast<size_t>(index % static_cast<int64_t>(frames.size()));
    const cv::Mat& timg = frames[j];
    const FaceState& ts = states[j];
    if (!state.tracked || !ts.tracked || source.empty() || identity.size() != model.rank(Attribute::Identity)) {
      if (faults) faults->region = cv::Mat::zeros(timg.size(), CV_8U);
      if (timing) ++timing->passed_through;
      return timg.clone();
    }
    const Topology& topo = model.topology();
    Clock::time_point t0 = Clock::now();
    Weights w{identity, state.expr, state.vis};
    if (w.expr.size() != model.rank(Attribute::Expression)) w.expr = model.mean_weights(Attribute::Expression);
    if (w.vis.size() != model.rank(Attribute::Viseme)) w.vis = model.mean_weights(Attribute::Viseme);
    const Eigen::VectorXf face = model.face(w);
    if (scale_identity.size() != identity.size() || scale_identity != identity) {
      const Weights neutral{identity, model.mean_weights(Attribute::Expression), model.mean_weights(Attribute::Viseme)};
      scale = cover_scale(topo, model.face(neutral), target_neutral);
      scale_identity = identity;
    }
    AlignOptions ao;
    ao.cover_scale = scale;
    AlignedFrame a = align_frame(topo, face, state.pose, source, ts.pose, timg.size(), ao);
    show_folded_vertices(topo, a);
    cv::Mat valid = valid_source(a, kValidMargin);
    if (timing) timing->align_ms += ms_since(t0);

    // The source's foreign pixels and vertices, parsed in its own colours
    // (before the gain) where it is composited.
    t0 = Clock::now();
    const bool measure = parse || faults;
    if (measure) seed_visitor(source, state, a);
    cv::Mat foreign;
    std::vector<uint8_t> foreign_vertex;
    if (measure && visitor) {
      FaceInput in;
      in.image = a.image;
      in.xy = a.target_xy;
      in.visible = a.visible;
      const FaceParse sp = visitor->parse(in);
      if (sp.valid) {
        const EyeLine eyes = eye_line(topo, a.target_xy);
        cv::Mat strands = hanging_strands(sp, eyes);  // its hair down a cheek painted over from its skin, as replay does
        if (parse) fill_strands(a.image, sp, strands, a.coverage);
        foreign = foreign_mask(sp, eyes, strands);
        foreign_vertex = foreign_vertices(sp, eyes, foreign, a.target_xy);
        foreign.setTo(0, brow_guard(topo, a.target_xy, iod[j], foreign.size(), &sp));
        for (int32_t v : core) foreign_vertex[static_cast<size_t>(v)] = 0;
      }
    }
    if (timing) timing->parse_ms += ms_since(t0);

    t0 = Clock::now();
    // Robust samples of both images over the same (valid) pixels, as replay
    // takes them but on 5×5 patches: the seam's differences every frame, the
    // colour fit every kRefitEvery composites (its gain field lives on the
    // mesh, so it follows the face in between).
    std::vector<uint8_t> want(mask.size());
    for (size_t v = 0; v < want.size(); ++v) want[v] = (mask[v] || skin[v]) && a.visible[v];
    const int radius = std::min(kMaxSampleRadius, sample_radius(iod[j]));
    const VertexColours sc = robust_vertex_colours(a.image, valid, a.target_xy, want, radius);
    const VertexColours tc = robust_vertex_colours(timg, valid, a.target_xy, want, radius);
    if (!gain.valid || ++gain_age >= kRefitEvery) {
      gain = gain_field(topo, sc, tc, skin);
      gain_age = 0;
    }
    std::vector<cv::Vec3f> source_colours = sc.colour;
    if (gain.valid) {
      apply_gain_in_place(a.image, a.coverage, topo, a.target_xy, gain);  // a is this frame's own
      source_colours = apply_gain(sc.colour, gain);
    }
    if (timing) timing->colour_ms += ms_since(t0);

    t0 = Clock::now();
    // The source side: the mask's vertices with valid samples in both, less
    // the mask's boundary loop, so the seam — that region's own boundary —
    // runs just inside the mask, where the rendered face is valid (replay's
    // comparator (a), the mask seam, without its occluder test and its
    // smoothing in time).
    std::vector<uint8_t> label(mask.size());
    for (size_t v = 0; v < label.size(); ++v)
      label[v] = mask[v] && !boundary[v] && a.visible[v] && sc.valid[v] && tc.valid[v];
    if (!foreign.empty() && parse) {
      for (size_t v = 0; v < label.size(); ++v) label[v] = label[v] && !foreign_vertex[v];
      valid.setTo(0, foreign);
    }
    std::vector<uint8_t> trusted = skin_like(sc, skin);
    const std::vector<uint8_t> target_skin = skin_like(tc, skin);
    for (size_t v = 0; v < trusted.size(); ++v) trusted[v] = trusted[v] && target_skin[v];
    BlendInput in;
    in.topology = &topo;
    in.xy = a.target_xy;
    in.visible = a.visible;
    in.source_label = label;
    in.aligned_source = a.image;
    in.target = timg;
    in.valid = valid;
    BlendOptions bo;
    bo.feather_px = static_cast<float>(std::clamp(0.06 * iod[j], 2.0, 10.0));
    in.seam_difference = seam_differences(tc.colour, source_colours, bo.membrane);
    in.seam_trusted = trusted;
    cv::Mat out, region;
    cv::Rect region_box;  // region is 0 outside it
    try {
      BlendOutput b = blend_frame(in, bo);
      out = std::move(b.image);
      region = std::move(b.region);
      region_box = b.box;
    } catch (const Error&) {  // too little of the face visible for a seam: the target frame
      out = timg.clone();
      region = cv::Mat::zeros(timg.size(), CV_8U);
    }
    if (timing) timing->blend_ms += ms_since(t0);

    t0 = Clock::now();
    if (parse || faults) {
      const FaceParse tp = front_parse(j, timg.size(), region_box);
      if (parse) {
        overlay_target_beard(out, timg, region, tp, topo, a.target_xy);
        if (visitor) overlay_target_brows(out, timg, region, tp, brow_sides(topo, a.target_xy, visitor->model().brows_under_hair));
        overlay_target_front(out, timg, region, tp);
      }
      if (faults) {
        if (!foreign.empty()) {
          faults->source_foreign = cv::countNonZero(foreign & region);
          faults->source_foreign_mask = foreign;
        }
        const OccluderKept kept = occluder_kept(out, timg, rim_labels(tp, timg), region);
        faults->target_rim_pixels = kept.pixels;
        faults->target_rims_kept = kept.kept;
        faults->target_rims_worst_side = kept.worst_side;
        faults->visitor_model = static_cast<bool>(visitor);
      }
    }
    if (faults) faults->region = region;
    if (timing) {
      timing->parse_ms += ms_since(t0);
      ++timing->composited;
    }
    return out;
  }
};

CompositePreview::CompositePreview(const FaceModel& model, std::string mask, bool parse)
    : impl_(std::make_unique<Impl>(model, std::move(mask), parse)) {}
CompositePreview::~CompositePreview() = default;

void CompositePreview::set_target(const std::string& dir, int max_frames) { impl_->load(dir, max_frames); }
const std::string& CompositePreview::target() const { return impl_->dir; }
int CompositePreview::target_frames() const { return static_cast<int>(impl_->frames.size()); }
size_t CompositePreview::target_parse_bytes() const {
  if (!impl_->parse) return 0;
  size_t n = 0;
  for (const FrontParts& f : impl_->front) n += f.labels.total() + sizeof(FrontParts);
  return n;
}
void CompositePreview::forget_visitor() { impl_->forget_visitor(); }

cv::Mat CompositePreview::compose(const cv::Mat& source, const FaceState& state, const Eigen::VectorXf& identity,
                                  int64_t index, CompositeTiming* timing, CompositeFaults* faults) {
  return impl_->compose(source, state, identity, index, timing, faults);
}

}  // namespace facebooth::daemon
