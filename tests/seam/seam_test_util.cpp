#include "seam_test_util.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <map>
#include <random>
#include <set>

#include <opencv2/imgproc.hpp>

namespace facebooth::test {

const FaceScene& face_scene() {
  static const FaceScene s = [] {
    const FaceModel m = FaceModel::load(FaceModel::default_path());
    FaceScene sc;
    sc.topo = m.topology();
    const Eigen::VectorXf f = m.face(m.mean());
    sc.P = Eigen::Map<const Eigen::Matrix3Xf>(f.data(), 3, m.vertex_count());
    std::vector<int32_t> all(m.vertex_count());
    for (int i = 0; i < m.vertex_count(); ++i) all[i] = i;
    sc.xy = project(Pose::frontal(25, {320, 200}), f, all).cast<float>();
    // The core below the brows (the nose, eye and mouth hull, as default_core
    // was before it took the brows in), so a bar fits between it and the edge.
    {
      std::vector<cv::Point2f> feats, hull;
      for (int l = 27; l <= 67; ++l) feats.push_back(cv::Point2f(f(3 * sc.topo.landmarks[l]), f(3 * sc.topo.landmarks[l] + 1)));
      cv::convexHull(feats, hull);
      for (int32_t v : default_core(m))
        if (cv::pointPolygonTest(hull, cv::Point2f(f(3 * v), f(3 * v + 1)), false) >= 0) sc.core.push_back(v);
    }
    const Eigen::Vector2f nose = sc.P.col(sc.topo.landmarks[30]).head<2>();
    float rmax = 0;
    for (int32_t v : sc.topo.boundary_loop) rmax = std::max(rmax, (sc.P.col(v).head<2>() - nose).norm());
    for (int i = 0; i < m.vertex_count(); ++i) sc.radius.push_back((sc.P.col(i).head<2>() - nose).norm() / rmax);
    float ycore = -1e9f, ytop = -1e9f;
    for (int32_t v : sc.core) ycore = std::max(ycore, sc.P(1, v));
    for (int i = 0; i < m.vertex_count(); ++i) ytop = std::max(ytop, sc.P(1, i));
    const std::set<int32_t> loop(sc.topo.boundary_loop.begin(), sc.topo.boundary_loop.end());
    for (int i = 0; i < m.vertex_count(); ++i) {
      const float h = (sc.P(1, i) - ycore) / (ytop - ycore);
      if (h > 0.35f && h < 0.75f && !loop.count(i)) sc.bar.push_back(i);
    }
    return sc;
  }();
  return s;
}

SeamProblem face_problem(const FaceScene& s, int frames, bool with_bar, uint32_t seed) {
  const int K = int(s.P.cols());
  SeamProblem p;
  p.vertex_count = K;
  p.edges = mesh_edges(s.topo);
  p.target_hard = s.topo.boundary_loop;
  p.source_hard = {s.core};
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0, 1.5f);
  std::vector<uint8_t> on_bar(K, 0);
  if (with_bar)
    for (int32_t v : s.bar) on_bar[v] = 1;
  const cv::Vec3f skin(110, 140, 190), identity(1.0f, 0.6f, 0.3f);
  for (int t = 0; t < frames; ++t) {
    std::vector<cv::Vec3f> src(K), tgt(K);
    const float breathe = 1 + 0.1f * std::sin(6.2831853f * float(t) / 40);
    for (int i = 0; i < K; ++i) {
      const float x = s.P(0, i), y = s.P(1, i);
      const cv::Vec3f clean = skin + cv::Vec3f(1, 1, 1) * (25 * std::sin(0.4f * x) * std::cos(0.3f * y));
      const float fade = std::max(0.0f, 1 - s.radius[i] / 0.7f);
      const cv::Vec3f n1(noise(rng), noise(rng), noise(rng)), n2(noise(rng), noise(rng), noise(rng));
      tgt[i] = clean + n1;
      src[i] = (on_bar[i] ? cv::Vec3f(30, 30, 30) : clean + identity * (90 * fade * fade * breathe)) + n2;
    }
    p.source.push_back(std::move(src));
    p.target.push_back(std::move(tgt));
    p.active.emplace_back(K, 1);
  }
  return p;
}

LoopCheck check_loops(const Topology& topo, const std::vector<uint8_t>& labels) {
  LoopCheck c;
  std::map<std::pair<int32_t, int32_t>, int32_t> third;  // half-edge a → b → third vertex
  for (const auto& t : topo.triangles)
    for (int k = 0; k < 3; ++k) third[{t[k], t[(k + 1) % 3]}] = t[(k + 2) % 3];
  auto full = [&](int32_t a, int32_t b, int32_t x) { return labels[a] && labels[b] && labels[x]; };
  for (const auto& [e, x] : third)
    if (full(e.first, e.second, x)) {
      const auto o = third.find({e.second, e.first});
      c.boundary_edges += o == third.end() || !full(e.second, e.first, o->second);
    }
  std::set<std::pair<int32_t, int32_t>> seen;
  for (const auto& loop : seam_loops(topo, labels)) {
    ++c.loops;
    if (loop.size() < 3) ++c.bad;
    for (size_t k = 0; k < loop.size(); ++k) {
      const int32_t a = loop[k], b = loop[(k + 1) % loop.size()];
      ++c.loop_edges;
      if (!labels[a]) ++c.bad;
      if (!seen.insert({a, b}).second) ++c.bad;  // each half-edge once
      const auto h = third.find({a, b});
      if (h == third.end() || !full(a, b, h->second)) {
        ++c.bad;
        continue;
      }
      const auto o = third.find({b, a});
      if (o != third.end() && full(b, a, o->second)) ++c.bad;
    }
  }
  return c;
}

}  // namespace facebooth::test
