// OnlineTracker: one frame in, its face state out (track.h).
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "pipeline/common/error.h"
#include "pipeline/track/track_internal.h"

namespace facebooth {

using namespace track_detail;

namespace {
constexpr int kFlowVertices = 80;

}  // namespace

struct OnlineTracker::Impl {
  Impl(const FaceModel& m, LandmarkDetector d, TrackOptions opt)
      : model(m), det(std::move(d)), o(opt), contour(m), flow(choose_flow_vertices(m, kFlowVertices)), filter(opt) {
    identity.w = model.mean_weights(Attribute::Identity);
  }

  const FaceModel& model;
  LandmarkDetector det;
  TrackOptions o;
  JawContour contour;
  FlowVertices flow;
  StateFilter filter;

  Identity identity;
  AttributeSystem id_sys;
  std::vector<IdentitySample> id_samples;
  int id_count = 0;
  int64_t id_last = -1'000'000;
  bool frozen = false;

  cv::Mat prev_gray;
  bool have_prev = false;
  bool ever_tracked = false;
  FitResult prev_fit;
  Landmarks68 prev_lm;
  std::vector<cv::Point2f> prev_flow_px;
  cv::Point2f last_centre{0, 0};
  int64_t prev_pts = 0;
  int64_t count = 0;

  Track out;
  bool keep = false;
  std::vector<FrameMarkers> markers;

  // Fewer than half the landmarks followed by LK: not the same face any more.
  static bool flow_lost(const std::vector<uchar>& status) {
    int ok = 0;
    for (int i = 0; i < kNumLandmarks && i < static_cast<int>(status.size()); ++i) ok += status[static_cast<size_t>(i)] != 0;
    return ok < kNumLandmarks / 2;
  }

  void lose() {
    have_prev = false;
    filter.reset();
  }

  const FaceState& push(const Frame& frame, const std::array<cv::Point2f, kNumLandmarks>* corrected) {
    if (frame.image.empty() || frame.image.type() != CV_8UC3)
      throw Error("track", "frame " + std::to_string(frame.index) + " is not an 8-bit BGR image");
    if (out.width == 0) {
      out.width = frame.image.cols;
      out.height = frame.image.rows;
      out.model_hash = model.hash();
    }
    cv::Mat gray;
    cv::cvtColor(frame.image, gray, cv::COLOR_BGR2GRAY);
    const double dt = count > 0 && frame.pts_us > prev_pts ? (frame.pts_us - prev_pts) * 1e-6 : 1.0 / 30.0;
    FaceState st;
    FrameMarkers m;
    Landmarks68 lm;
    bool have_lm = false;
    std::vector<cv::Point2f> flowed;
    std::vector<uchar> status;
    const bool use_prev = have_prev && !prev_gray.empty() && prev_gray.size() == gray.size();
    if (use_prev) {
      std::vector<cv::Point2f> pts(prev_lm.pt.begin(), prev_lm.pt.end());
      if (o.use_flow) pts.insert(pts.end(), prev_flow_px.begin(), prev_flow_px.end());
      std::vector<float> err;
      cv::calcOpticalFlowPyrLK(prev_gray, gray, pts, flowed, status, err, cv::Size(15, 15), 2,
                               cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03));
      for (size_t i = 0; i < status.size(); ++i)
        if (err[i] > 25.0f) status[i] = 0;
    }
    if (corrected) {
      std::copy(corrected->begin(), corrected->end(), lm.pt.begin());
      lm.box = box_from_landmarks(lm);
      have_lm = true;
      st.keyframe = true;
    } else if (use_prev && flow_lost(status)) {
      // The image under the face stopped matching the last frame (cut, occlusion,
      // the face left): only a detection may say the face is still there.
    } else if (use_prev) {
      Landmarks68 predicted = prev_lm;
      for (int i = 0; i < kNumLandmarks; ++i)
        if (status[static_cast<size_t>(i)]) predicted.pt[static_cast<size_t>(i)] = flowed[static_cast<size_t>(i)];
      lm = det.fit(frame.image, box_from_landmarks(predicted), o.subpixel);
      have_lm = true;
    }
    if (!have_lm) {
      const int up = o.detect_upsample >= 0 ? o.detect_upsample : (std::min(gray.cols, gray.rows) < 400 ? 1 : 0);
      const std::vector<cv::Rect2f> faces = det.detect_faces(frame.image, up);
      st.detected = true;
      if (faces.empty()) return store(frame, st, m);
      size_t pick = 0;  // largest first; after a loss the one nearest the last face
      if (ever_tracked) {
        double best = 1e300;
        for (size_t i = 0; i < faces.size(); ++i) {
          const cv::Point2f c(faces[i].x + faces[i].width / 2, faces[i].y + faces[i].height / 2);
          const double d = std::hypot(c.x - last_centre.x, c.y - last_centre.y);
          if (d < best) best = d, pick = i;
        }
      }
      lm = det.fit(frame.image, faces[pick], o.subpixel);
    }
    st.landmarks = lm;
    m.vertices.assign(model.topology().landmarks.begin(), model.topology().landmarks.end());
    std::vector<Eigen::Vector2d> pts;
    std::vector<double> wts;
    for (int i = 0; i < kNumLandmarks; ++i) {
      pts.emplace_back(lm.pt[static_cast<size_t>(i)].x, lm.pt[static_cast<size_t>(i)].y);
      wts.push_back(!corrected && i <= 16 ? o.jaw_weight : 1.0);
    }
    if (use_prev && o.use_flow && !corrected) {
      for (size_t k = 0; k < flow.vertices.size(); ++k) {
        const size_t i = kNumLandmarks + k;
        if (i >= status.size() || !status[i]) continue;
        if ((prev_fit.pose.R * flow.normals.col(static_cast<Eigen::Index>(k))).z() > -0.3) continue;  // turned away
        m.vertices.push_back(flow.vertices[k]);
        pts.emplace_back(flowed[i].x, flowed[i].y);
        wts.push_back(o.flow_weight);
      }
    }
    m.points.resize(2, static_cast<Eigen::Index>(pts.size()));
    m.weights.resize(static_cast<Eigen::Index>(pts.size()));
    for (size_t i = 0; i < pts.size(); ++i) {
      m.points.col(static_cast<Eigen::Index>(i)) = pts[i];
      m.weights[static_cast<Eigen::Index>(i)] = wts[i];
    }
    const double iod = inter_ocular(lm);
    FitResult fit = fit_frame(model, identity, m, kNumLandmarks, use_prev ? &prev_fit : nullptr, &contour, o, iod,
                              use_prev ? 2 : 4);
    const cv::Point2f centre = (lm.pt[36] + lm.pt[45] + lm.pt[57]) * (1.0f / 3.0f);
    const bool inside = centre.x >= 0 && centre.y >= 0 && centre.x < gray.cols && centre.y < gray.rows;
    if (!(fit.error_iod <= o.lost_iod) || !inside || iod < 4.0) {
      lose();
      prev_gray = gray;
      return store(frame, st, FrameMarkers{});
    }
    // Identity over many frames: one summed normal system, then held.
    const float conf = confidence_from_error(fit.error_iod);
    if (!frozen && fit.error_iod <= kIdentitySampleIod && count - id_last >= o.identity_spacing && !corrected) {
      const std::vector<int32_t> v(m.vertices.begin(), m.vertices.begin() + kNumLandmarks);
      id_sys += attribute_system_2d(model, Attribute::Identity, Weights{identity.w, fit.expr, fit.vis}, fit.pose, v,
                                    m.points.leftCols(kNumLandmarks), m.weights.head(kNumLandmarks));
      identity.w = solve_attribute(model, Attribute::Identity, id_sys, o.identity_ridge);
      id_samples.push_back({m, fit, iod});
      id_last = count;
      if (++id_count >= o.identity_frames) {
        // Bounded: identity_frames samples, then the joint refinement, then held.
        refine_identity(model, id_samples, identity, o, &contour);
        id_samples.clear();
        frozen = true;
        const FitResult warm = fit;
        fit = fit_frame(model, identity, m, kNumLandmarks, &warm, &contour, o, iod, 2);
      }
    }
    if (corrected) filter.reset();
    if (o.filter) filter.apply(fit, dt, 2.5 * iod);
    st.tracked = true;
    st.confidence = conf;
    st.pose = fit.pose;
    st.expr = fit.expr;
    st.vis = fit.vis;
    st.landmark_error_iod = landmark_error_iod(model, identity, fit, m, iod);
    have_prev = true;
    ever_tracked = true;
    prev_fit = fit;
    prev_lm = lm;
    last_centre = centre;
    const Eigen::Matrix2Xd fp =
        ((fit.pose.s * fit.pose.R.topRows<2>()) * face_points(model, identity, fit.expr, fit.vis, flow.vertices))
            .colwise() + fit.pose.t;
    prev_flow_px.resize(flow.vertices.size());
    for (size_t k = 0; k < flow.vertices.size(); ++k)
      prev_flow_px[k] = cv::Point2f(static_cast<float>(fp(0, static_cast<Eigen::Index>(k))),
                                    static_cast<float>(fp(1, static_cast<Eigen::Index>(k))));
    prev_gray = gray;
    return store(frame, st, std::move(m));
  }

  const FaceState& store(const Frame& frame, FaceState st, FrameMarkers m) {
    if (!st.tracked) {
      lose();
      st.expr = model.mean_weights(Attribute::Expression);
      st.vis = model.mean_weights(Attribute::Viseme);
    }
    prev_pts = frame.pts_us;
    ++count;
    out.frames.push_back(std::move(st));
    out.pts_us.push_back(frame.pts_us);
    if (keep) markers.push_back(std::move(m));
    return out.frames.back();
  }
};

OnlineTracker::OnlineTracker(const FaceModel& model, LandmarkDetector detector, TrackOptions options)
    : impl_(std::make_unique<Impl>(model, std::move(detector), options)) {}
OnlineTracker::~OnlineTracker() = default;
OnlineTracker::OnlineTracker(OnlineTracker&&) noexcept = default;
OnlineTracker& OnlineTracker::operator=(OnlineTracker&&) noexcept = default;

const FaceState& OnlineTracker::push(const Frame& frame, const std::array<cv::Point2f, kNumLandmarks>* corrected) {
  return impl_->push(frame, corrected);
}
const Eigen::VectorXf& OnlineTracker::identity() const { return impl_->identity.w; }
const Eigen::Matrix3Xf& OnlineTracker::identity_offsets() const { return impl_->identity.offsets; }
bool OnlineTracker::identity_frozen() const { return impl_->frozen; }
void OnlineTracker::keep_markers(bool on) { impl_->keep = on; }
const std::vector<FrameMarkers>& OnlineTracker::markers() const { return impl_->markers; }

Track OnlineTracker::track() const {
  Track t = impl_->out;
  t.identity = impl_->identity.w;
  t.identity_offsets = impl_->identity.offsets;
  if (t.fps <= 0 && t.pts_us.size() >= 2 && t.pts_us.back() > t.pts_us.front())
    t.fps = static_cast<double>(t.pts_us.size() - 1) * 1e6 / static_cast<double>(t.pts_us.back() - t.pts_us.front());
  return t;
}

}  // namespace facebooth
