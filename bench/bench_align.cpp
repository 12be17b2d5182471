// Benchmark of spatial alignment (Eq. 5) and retiming (Eq. 6 + DTW). One JSON object per line.
//   bench_align [MODEL_FILE]   (default: the installed default model)
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "pipeline/align/align.h"
#include "pipeline/common/error.h"
#include "pipeline/model/model.h"
#include "pipeline/retime/retime.h"

using namespace facebooth;
using Clock = std::chrono::steady_clock;

namespace {
struct Timing {
  double wall_ms = 0, cpu_ms = 0;  // per call; on a busy shared machine wall also counts waits for a core
};
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}
template <typename F>
Timing time_ms(int n, F&& f) {
  const auto t0 = Clock::now();
  const double c0 = thread_cpu_ms();
  for (int i = 0; i < n; ++i) f();
  return {std::chrono::duration<double, std::milli>(Clock::now() - t0).count() / n, (thread_cpu_ms() - c0) / n};
}
void emit(const std::string& metric, Timing t, nlohmann::json context) {
  nlohmann::json j = {{"bench", "align"}, {"metric", metric}, {"value", t.wall_ms}, {"unit", "ms"},
                      {"cpu_ms", t.cpu_ms}, {"threads", 1}};
  j.update(context);
  std::printf("%s\n", j.dump().c_str());
}
}  // namespace

int main(int argc, char** argv) try {
  const FaceModel m = FaceModel::load(argc > 1 ? argv[1] : FaceModel::default_path());
  const Topology& topo = m.topology();
  const Eigen::VectorXf f = m.face(m.named_weights("mean", "smile", "aa"));
  // A face about 250 px tall in a 640×480 frame, turned between source and target.
  const Pose source = Pose::frontal(14, {320, 170});
  Pose target = Pose::frontal(13, {330, 180});
  target.R = target.R * Eigen::AngleAxisd(0.35, Eigen::Vector3d::UnitY()).toRotationMatrix();
  cv::Mat frame(480, 640, CV_8UC3);
  cv::randu(frame, cv::Scalar::all(0), cv::Scalar::all(255));
  volatile int sink = 0;
  const int n1 = 200;
  const Timing ms = time_ms(n1, [&] { sink = sink + align_frame(topo, f, source, frame, target, frame.size()).coverage.rows; });
  const AlignedFrame a = align_frame(topo, f, source, frame, target, frame.size());
  emit("align_frame_640x480", ms, {{"vertices", m.vertex_count()}, {"triangles", topo.triangles.size()},
                                        {"covered_px", cv::countNonZero(a.coverage)}, {"iterations", n1}});
  const auto mask = region_mask(topo, "mouth");
  emit("preview_frame_640x480", time_ms(n1, [&] { sink = sink + preview_frame(frame, a, topo, mask, true).rows; }),
       {{"iterations", n1}});

  // 300 × 300 frames of lip motion (10 s at 30 fps), a warped copy as the target.
  std::vector<Eigen::Matrix3Xf> s, t;
  const Weights rest = m.named_weights("mean", "neutral", "rest");
  const Eigen::VectorXf aa = m.named_weights("mean", "neutral", "aa").vis;
  for (int k = 0; k < 300; ++k)
    for (int side = 0; side < 2; ++side) {
      const double tt = k / 30.0 + side * 0.2 * std::sin(2 * M_PI * k / 299.0);
      Weights w = rest;
      w.vis = rest.vis + static_cast<float>(0.5 + 0.5 * std::sin(2 * M_PI * 1.1 * tt)) * (aa - rest.vis);
      (side ? t : s).push_back(lip_loop(topo.inner_lip_loop, m.face(w)));
    }
  const int n2 = 10;
  const nlohmann::json ctx = {{"frames", {300, 300}}, {"loop_vertices", topo.inner_lip_loop.size()}, {"iterations", n2}};
  emit("retime_cost_matrix_300x300", time_ms(n2, [&] { sink = sink + static_cast<int>(retime_cost_matrix(s, t).rows()); }), ctx);
  const Eigen::MatrixXd c = retime_cost_matrix(s, t);
  emit("dtw_300x300", time_ms(n2, [&] { sink = sink + static_cast<int>(dtw(c).path.size()); }), ctx);
  emit("retime_300x300", time_ms(n2, [&] { sink = sink + static_cast<int>(retime(s, t, {}).map.size()); }), ctx);
  return 0;
} catch (const Error& e) {
  std::fprintf(stderr, "bench_align: %s\n", e.what());
  return 1;
}
