// Benchmark of the seam solve (§6, Eq. 7–8 + min-cut): 300 frames on the
// default model's mesh and on a ~2000-vertex grid, temporal and per-frame.
// One JSON object per line. Goal: ≤ 1 s for 300 frames at
// 469 vertices on one core.
//   bench_seam [MODEL_FILE]   (default: the installed default model)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>
#include <sys/resource.h>

#include "pipeline/common/error.h"
#include "pipeline/model/model.h"
#include "pipeline/seam/seam.h"

using namespace facebooth;
using Clock = std::chrono::steady_clock;

namespace {

// A face-like sequence: aligned source = target + a difference that is large
// in the middle and fades out at 70 % of the radius, a dark bar across the
// upper part, independent noise σ = 1.5 per frame on both (as in tests/seam).
SeamProblem sequence(const Topology& topo, const Eigen::Matrix2Xf& xy, const std::vector<int32_t>& core, int frames) {
  const int K = int(xy.cols());
  SeamProblem p;
  p.vertex_count = K;
  p.edges = mesh_edges(topo);
  p.target_hard = topo.boundary_loop;
  p.source_hard = {core};
  const Eigen::Vector2f lo = xy.rowwise().minCoeff(), hi = xy.rowwise().maxCoeff(), mid = (lo + hi) / 2;
  const float radius = (hi - lo).maxCoeff() / 2;
  std::mt19937 rng(1);
  std::normal_distribution<float> noise(0, 1.5f);
  for (int t = 0; t < frames; ++t) {
    std::vector<cv::Vec3f> s(K), g(K);
    for (int i = 0; i < K; ++i) {
      const Eigen::Vector2f q = (xy.col(i) - mid) / radius;
      const cv::Vec3f clean = cv::Vec3f(110, 140, 190) + cv::Vec3f(1, 1, 1) * (25 * std::sin(4 * q.x()) * std::cos(3 * q.y()));
      const float fade = std::max(0.0f, 1 - q.norm() / 0.7f);
      const bool bar = q.y() > 0.72f && q.y() < 0.82f;
      g[i] = clean + cv::Vec3f(noise(rng), noise(rng), noise(rng));
      s[i] = (bar ? cv::Vec3f(30, 30, 30) : clean + cv::Vec3f(90, 54, 27) * (fade * fade)) +
             cv::Vec3f(noise(rng), noise(rng), noise(rng));
    }
    p.source.push_back(std::move(s));
    p.target.push_back(std::move(g));
    p.active.emplace_back(K, 1);
  }
  return p;
}

// An n × n grid mesh in the plane (y up), its border as the boundary loop.
Topology grid(int n, Eigen::Matrix2Xf& xy) {
  Topology t;
  xy.resize(2, n * n);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) xy.col(r * n + c) << float(c), float(r);
  for (int r = 0; r + 1 < n; ++r)
    for (int c = 0; c + 1 < n; ++c) {
      const int v = r * n + c;
      t.triangles.push_back({v, v + 1, v + n + 1});
      t.triangles.push_back({v, v + n + 1, v + n});
    }
  for (int c = 0; c < n - 1; ++c) t.boundary_loop.push_back(c);
  for (int r = 0; r < n - 1; ++r) t.boundary_loop.push_back(r * n + n - 1);
  for (int c = n - 1; c > 0; --c) t.boundary_loop.push_back((n - 1) * n + c);
  for (int r = n - 1; r > 0; --r) t.boundary_loop.push_back(r * n);
  return t;
}

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;
}

void run(const std::string& mesh, const SeamProblem& base, int repeats) {
  for (bool temporal : {true, false}) {
    SeamProblem p = base;
    p.temporal = temporal;
    std::vector<double> secs, cpu;
    SeamLabels l;
    for (int k = 0; k < repeats; ++k) {
      const auto t0 = Clock::now();
      const std::clock_t c0 = std::clock();
      l = solve_seam(p);
      cpu.push_back(double(std::clock() - c0) / CLOCKS_PER_SEC);
      secs.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
    }
    std::sort(secs.begin(), secs.end());
    std::sort(cpu.begin(), cpu.end());
    const nlohmann::json j = {{"bench", "seam_solve"},
                              {"mesh", mesh},
                              {"temporal", temporal},
                              {"frames", p.source.size()},
                              {"vertices", p.vertex_count},
                              {"seconds", secs[0]},
                              {"seconds_median", secs[secs.size() / 2]},
                              {"cpu_seconds", cpu[0]},  // process CPU time: less sensitive to a busy machine
                              {"repeats", repeats},
                              {"threads", 1},
                              {"lambda", l.lambda},
                              {"label_change_rate", label_change_rate(p, l)},
                              {"seam_colour_difference", seam_colour_difference(p, l)},
                              {"peak_rss_mb", peak_rss_mb()}};  // of the process so far
    std::printf("%s\n", j.dump().c_str());
  }
}

}  // namespace

int main(int argc, char** argv) try {
  const int frames = 300;
  {
    const FaceModel m = FaceModel::load(argc > 1 ? argv[1] : FaceModel::default_path());
    const Eigen::VectorXf f = m.face(m.mean());
    std::vector<int32_t> all(m.vertex_count());
    for (int i = 0; i < m.vertex_count(); ++i) all[i] = i;
    const Eigen::Matrix2Xf xy = project(Pose::frontal(25, {320, 200}), f, all).cast<float>();
    run("default", sequence(m.topology(), xy, default_core(m), frames), 5);
  }
  {
    Eigen::Matrix2Xf xy;
    const int n = 45;  // 2025 vertices
    const Topology t = grid(n, xy);
    std::vector<int32_t> core;
    for (int v = 0; v < n * n; ++v)
      if ((xy.col(v) - Eigen::Vector2f(n / 2, n / 2)).norm() < 0.25f * n) core.push_back(v);
    // Image orientation (y down) like a projected face, so the bar is near the top.
    Eigen::Matrix2Xf img = xy;
    img.row(1) = float(n - 1) - xy.row(1).array();
    run("grid45", sequence(t, img, core, frames), 3);
  }
  return 0;
} catch (const Error& e) {
  std::fprintf(stderr, "bench_seam: %s\n", e.what());
  return 1;
}
