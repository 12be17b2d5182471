// faceboothd: the kiosk's live composite preview (composite_preview.h).
#include "firmware-app/daemon/composite_preview.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <vector>

#include "pipeline/align/align.h"
#include "pipeline/blend/blend.h"
#include "pipeline/colour/colour.h"
#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"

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

  GainField gain;  // the last colour fit, and how many composites ago
  int gain_age = 0;
  // The cover scale for the last identity seen.
  Eigen::VectorXf scale_identity;
  double scale = 1;

  Impl(const FaceModel& m, std::string mask_spec) : model(m), mask_name(std::move(mask_spec)) {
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
    frames = std::move(f);
    dir = folder;
    scale_identity.resize(0);
    gain = GainField();
  }

  cv::Mat compose(const cv::Mat& source, const FaceState& state, const Eigen::VectorXf& identity, int64_t index,
                  CompositeTiming* timing) {
    if (frames.empty()) throw Error("composite preview: no target set");
    const size_t j = static_cast<size_t>(index % static_cast<int64_t>(frames.size()));
    const cv::Mat& timg = frames[j];
    const FaceState& ts = states[j];
    if (!state.tracked || !ts.tracked || source.empty() || identity.size() != model.rank(Attribute::Identity)) {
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
    const cv::Mat valid = valid_source(a, kValidMargin);
    if (timing) timing->align_ms += ms_since(t0);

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
    cv::Mat out;
    try {
      out = blend_frame(in, bo).image;
    } catch (const Error&) {  // too little of the face visible for a seam: the target frame
      out = timg.clone();
    }
    if (timing) {
      timing->blend_ms += ms_since(t0);
      ++timing->composited;
    }
    return out;
  }
};

CompositePreview::CompositePreview(const FaceModel& model, std::string mask)
    : impl_(std::make_unique<Impl>(model, std::move(mask))) {}
CompositePreview::~CompositePreview() = default;

void CompositePreview::set_target(const std::string& dir, int max_frames) { impl_->load(dir, max_frames); }
const std::string& CompositePreview::target() const { return impl_->dir; }
int CompositePreview::target_frames() const { return static_cast<int>(impl_->frames.size()); }

cv::Mat CompositePreview::compose(const cv::Mat& source, const FaceState& state, const Eigen::VectorXf& identity,
                                  int64_t index, CompositeTiming* timing) {
  return impl_->compose(source, state, identity, index, timing);
}

}  // namespace facebooth::daemon
