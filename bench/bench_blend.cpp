// Benchmark of the blend stage (§6 compositing) at 640×480 with the default
// 469-vertex mesh, the classic-swap comparator and the eval metrics; the
// flicker figure also at 1920×1080 (the same frames scaled 3×): on the face's
// crop (FaceFlickerMeter, replay's) and on the half-size frame (what replay
// measured before). One JSON object per line.
//   bench_blend [MODEL_FILE]   (default: the installed default model)
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include <opencv2/imgproc.hpp>

#include "pipeline/blend/blend.h"
#include "pipeline/blend/face_flicker.h"
#include "pipeline/common/error.h"
#include "pipeline/model/model.h"

using namespace facebooth;
using Clock = std::chrono::steady_clock;

namespace {
void emit(const std::string& metric, double value, const std::string& unit, int iterations, const nlohmann::json& extra = {}) {
  nlohmann::json j = {{"bench", "blend"}, {"metric", metric}, {"value", value}, {"unit", unit},
                      {"width", 640},     {"height", 480},    {"iterations", iterations}, {"threads", 1}};
  if (extra.is_object()) j.update(extra);
  std::printf("%s\n", j.dump().c_str());
}
template <typename F>
double time_ms(int n, F&& f) {
  f();  // warm-up
  const auto t0 = Clock::now();
  for (int i = 0; i < n; ++i) f();
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count() / n;
}
cv::Mat texture(double phase) {
  cv::Mat t(480, 640, CV_8UC3);
  for (int y = 0; y < t.rows; ++y)
    for (int x = 0; x < t.cols; ++x)
      for (int c = 0; c < 3; ++c)
        t.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uint8_t>(120 + 45 * std::sin(0.21 * (x + phase) + c) * std::cos(0.17 * y - c));
  return t;
}
}  // namespace

int main(int argc, char** argv) try {
  const FaceModel m = FaceModel::load(argc > 1 ? argv[1] : FaceModel::default_path());
  std::vector<int32_t> all(static_cast<size_t>(m.vertex_count()));
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int32_t>(i);
  const Eigen::VectorXf face = m.face(m.mean());
  const Pose pose = Pose::frontal(18, {320, 240});
  BlendInput in;
  in.topology = &m.topology();
  in.xy = project(pose, face, all).cast<float>();
  in.source_label.assign(all.size(), 1);
  for (int32_t v : m.topology().boundary_loop) in.source_label[static_cast<size_t>(v)] = 0;
  in.target = texture(0);
  in.target.convertTo(in.aligned_source, -1, 1.1, 12);
  BlendOutput out;
  const int n = 200;
  const double ms = time_ms(n, [&] { out = blend_frame(in); });
  emit("blend_frame", ms, "ms", n,
       {{"vertices", m.vertex_count()}, {"seam_vertices", out.seam_vertices}, {"region_vertices", out.region_vertices},
        {"region_px", cv::countNonZero(out.region)}});
  in.seam_loops = {m.topology().boundary_loop};
  std::fill(in.source_label.begin(), in.source_label.end(), 1);
  emit("blend_frame_boundary_seam", time_ms(n, [&] { out = blend_frame(in); }), "ms", n,
       {{"seam_vertices", out.seam_vertices}, {"region_px", cv::countNonZero(out.region)}});

  std::array<cv::Point2f, 68> lm_s, lm_t;
  const Eigen::Matrix2Xd pt = project(pose, face, std::vector<int32_t>(m.topology().landmarks.begin(), m.topology().landmarks.end()));
  for (int i = 0; i < 68; ++i) {
    lm_t[static_cast<size_t>(i)] = cv::Point2f(static_cast<float>(pt(0, i)), static_cast<float>(pt(1, i)));
    lm_s[static_cast<size_t>(i)] = lm_t[static_cast<size_t>(i)] * 0.97f + cv::Point2f(8, -5);
  }
  cv::Mat swapped;
  const int n2 = 20;
  emit("classic_swap", time_ms(n2, [&] { swapped = classic_swap(in.aligned_source, lm_s, in.target, lm_t); }), "ms", n2);
  const cv::Mat hull = landmark_hull_mask(in.target.size(), lm_t);
  volatile double sink = 0;
  emit("psnr_inside", time_ms(n, [&] { sink = sink + psnr_inside(swapped, in.target, hull); }), "ms", n);
  std::vector<cv::Mat> frames;
  for (int t = 0; t < 11; ++t) frames.push_back(texture(0.7 * t));
  const std::vector<cv::Mat> masks(frames.size(), hull);
  const int n3 = 3;
  emit("temporal_flicker_per_frame", time_ms(n3, [&] { sink = sink + temporal_flicker(frames, frames, masks); }) / 10, "ms", n3);
  const auto face_flicker = [&](const std::vector<cv::Mat>& f, const std::vector<cv::Mat>& k) {
    FaceFlickerMeter meter;
    for (size_t t = 0; t < f.size(); ++t) meter.add(f[t], {f[t]}, k[t]);
    sink = sink + meter.flicker();
  };
  emit("face_flicker_per_frame", time_ms(n3, [&] { face_flicker(frames, masks); }) / 11, "ms", n3,
       {{"face_px", cv::countNonZero(hull)}});
  std::vector<cv::Mat> big, big_masks;
  for (size_t t = 0; t < frames.size(); ++t) {
    cv::Mat f, k;
    cv::resize(frames[t], f, {1920, 1440}, 0, 0, cv::INTER_LINEAR);
    cv::resize(masks[t], k, {1920, 1440}, 0, 0, cv::INTER_NEAREST);
    big.push_back(f(cv::Rect(0, 180, 1920, 1080)).clone());  // 1920×1080, the face 3× as wide
    big_masks.push_back(k(cv::Rect(0, 180, 1920, 1080)).clone());
  }
  const nlohmann::json hd = {{"width", 1920}, {"height", 1080}, {"face_px", cv::countNonZero(big_masks[0])}};
  emit("face_flicker_per_frame_1080p", time_ms(n3, [&] { face_flicker(big, big_masks); }) / 11, "ms", n3, hd);
  emit("half_frame_flicker_per_frame_1080p", time_ms(n3, [&] {
         FlickerMeter meter;
         for (size_t t = 0; t < big.size(); ++t) {
           cv::Mat f, k;
           cv::resize(big[t], f, {960, 540}, 0, 0, cv::INTER_AREA);
           cv::resize(big_masks[t], k, {960, 540}, 0, 0, cv::INTER_NEAREST);
           meter.add(f, {f}, k);
         }
         sink = sink + meter.flicker();
       }) / 11, "ms", n3, hd);
  return 0;
} catch (const Error& e) {
  std::fprintf(stderr, "bench_blend: %s\n", e.what());
  return 1;
}
