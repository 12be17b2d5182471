// solve_seam against a brute-force twin: on small random problems the energy
// of Eq. 7–8 is written out again here from the paper's definitions and every
// labelling of the free vertex-frames is enumerated.
#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "pipeline/common/error.h"
#include "pipeline/seam/seam.h"

using namespace facebooth;

namespace {

double norm3(const cv::Vec3f& a, const cv::Vec3f& b) {
  return std::sqrt(double(a[0] - b[0]) * (a[0] - b[0]) + double(a[1] - b[1]) * (a[1] - b[1]) +
                   double(a[2] - b[2]) * (a[2] - b[2]));
}

// The energy from the definitions (NOTES.md Eq. 7–8, λ = Σ W_s / Σ W_t), for
// labels L[t][i] already holding the fixed ones.
struct Twin {
  const SeamProblem& p;
  double lambda = 0;
  explicit Twin(const SeamProblem& pr) : p(pr) {
    double ws = 0, wt = 0;
    for_each([&](double w) { ws += w; }, [&](double w) { wt += w; });
    lambda = p.lambda > 0 ? p.lambda : (wt > 0 ? ws / wt : 0);
  }
  template <typename S, typename Tm>
  void for_each(S&& spatial, Tm&& temporal, const std::vector<std::vector<uint8_t>>* L = nullptr) const {
    const int T = int(p.source.size());
    for (int t = 0; t < T; ++t)
      for (const auto& e : p.edges) {
        const int i = e[0], j = e[1];
        if (!p.active[t][i] && !p.active[t][j]) continue;
        const double w = norm3(p.source[t][i], p.target[t][i]) + norm3(p.source[t][j], p.target[t][j]);
        if (!L || (*L)[t][i] != (*L)[t][j]) spatial(w);
      }
    if (!p.temporal) return;
    for (int t = 0; t + 1 < T; ++t)
      for (int i = 0; i < p.vertex_count; ++i) {
        if (!p.active[t][i] || !p.active[t + 1][i]) continue;
        const double w = 1 / (norm3(p.source[t][i], p.source[t + 1][i]) + p.epsilon) +
                         1 / (norm3(p.target[t][i], p.target[t + 1][i]) + p.epsilon);
        if (!L || (*L)[t][i] != (*L)[t + 1][i]) temporal(w);
      }
  }
  double cost(const std::vector<std::vector<uint8_t>>& L) const {
    double c = 0;
    for_each([&](double w) { c += w; }, [&](double w) { c += lambda * w; }, &L);
    return c;
  }
  // -1 = free, else the fixed label.
  int fixed(int t, int i) const {
    if (!p.active[t][i]) return 0;
    for (int v : p.target_hard)
      if (v == i) return 0;
    if (!p.source_hard.empty())
      for (int v : p.source_hard[p.source_hard.size() == 1 ? 0 : t])
        if (v == i) return 1;
    return -1;
  }
};

SeamProblem random_problem(std::mt19937& rng) {
  // At most 14 free vertex-frames: T·K less one target and one source vertex a frame.
  std::uniform_real_distribution<double> u(0, 1);
  const int T = std::uniform_int_distribution<int>(1, 3)(rng);
  const int K = std::uniform_int_distribution<int>(3, 14 / T + 2)(rng);
  SeamProblem p;
  p.vertex_count = K;
  for (int i = 0; i < K; ++i)
    for (int j = i + 1; j < K; ++j)
      if (u(rng) < 0.55) p.edges.push_back({i, j});
  // Colours as a face would have: a few clusters plus noise, so both cheap and dear edges occur.
  std::uniform_real_distribution<float> c(0, 255);
  std::normal_distribution<float> n(0, 6);
  const cv::Vec3f base[2] = {{c(rng), c(rng), c(rng)}, {c(rng), c(rng), c(rng)}};
  p.source.resize(T);
  p.target.resize(T);
  p.active.resize(T);
  for (int t = 0; t < T; ++t)
    for (int i = 0; i < K; ++i) {
      const cv::Vec3f b = base[i % 2];
      p.target[t].push_back(b + cv::Vec3f(n(rng), n(rng), n(rng)));
      p.source[t].push_back(u(rng) < 0.5 ? p.target[t].back() + cv::Vec3f(n(rng), n(rng), n(rng))
                                         : cv::Vec3f(c(rng), c(rng), c(rng)));
      p.active[t].push_back(u(rng) < 0.85);
    }
  p.target_hard = {0};
  if (u(rng) < 0.5) {
    p.source_hard = {{K - 1}};
  } else {
    p.source_hard.resize(T);
    for (int t = 0; t < T; ++t) p.source_hard[t] = {1 + int(u(rng) * (K - 1))};
  }
  p.temporal = u(rng) < 0.75;
  p.epsilon = 0.5 + 4 * u(rng);
  p.lambda = u(rng) < 0.2 ? 0.5 + 3 * u(rng) : 0;
  return p;
}

}  // namespace

TEST_CASE("min-cut equals brute force on 200 random seam problems (labels, cost, lambda)") {
  std::mt19937 rng(2011);
  int checked = 0, with_temporal = 0, max_free = 0;
  double worst_rel = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const SeamProblem p = random_problem(rng);
    const Twin twin(p);
    const int T = int(p.source.size()), K = p.vertex_count;
    std::vector<std::array<int, 2>> free;
    std::vector<std::vector<uint8_t>> L(T, std::vector<uint8_t>(K, 0));
    for (int t = 0; t < T; ++t)
      for (int i = 0; i < K; ++i) {
        const int f = twin.fixed(t, i);
        if (f < 0) free.push_back({t, i});
        else L[t][i] = uint8_t(f);
      }
    REQUIRE(free.size() <= 14);
    max_free = std::max(max_free, int(free.size()));
    // All 2^n labellings; the optimum, and the intersection of the optimal
    // source sets (the smallest optimal source region, which solve_seam returns).
    double best = 1e300;
    std::vector<double> costs(size_t(1) << free.size());
    for (size_t m = 0; m < costs.size(); ++m) {
      for (size_t b = 0; b < free.size(); ++b) L[free[b][0]][free[b][1]] = (m >> b) & 1;
      costs[m] = twin.cost(L);
      best = std::min(best, costs[m]);
    }
    const double tol = 1e-9 * (1 + best);
    size_t smallest = ~size_t(0);
    for (size_t m = 0; m < costs.size(); ++m)
      if (costs[m] <= best + tol) smallest &= m;
    smallest &= costs.size() - 1;
    CHECK(costs[smallest] <= best + tol);

    const SeamLabels got = solve_seam(p);
    INFO("trial " << trial << ": K " << K << ", T " << T << ", free " << free.size() << ", temporal "
                  << p.temporal << ", brute-force optimum " << best << ", min-cut " << got.cut_cost);
    REQUIRE(got.source.size() == size_t(T));
    CHECK(std::abs(got.cut_cost - best) <= tol);
    CHECK(std::abs(twin.cost(got.source) - best) <= tol);
    CHECK(std::abs(seam_cost(p, got.source) - best) <= tol);
    const bool has_temporal = p.temporal && T > 1 && twin.lambda > 0;
    if (has_temporal) CHECK(std::abs(got.lambda - twin.lambda) <= 1e-12 * twin.lambda);
    with_temporal += has_temporal;
    for (size_t b = 0; b < free.size(); ++b) CHECK(got.source[free[b][0]][free[b][1]] == ((smallest >> b) & 1));
    for (int t = 0; t < T; ++t)
      for (int i = 0; i < K; ++i)
        if (twin.fixed(t, i) >= 0) CHECK(got.source[t][i] == twin.fixed(t, i));
    worst_rel = std::max(worst_rel, std::abs(got.cut_cost - best) / (1 + best));
    ++checked;
  }
  INFO("problems " << checked << ", with temporal edges " << with_temporal << ", most free vertex-frames "
                   << max_free << ", worst relative cost gap " << worst_rel);
  CHECK(checked == 200);
  CHECK(with_temporal >= 50);
  CHECK(max_free >= 12);
  CHECK(worst_rel < 1e-12);
}

TEST_CASE("mask comparator: the active vertices minus the boundary, costed with the same weights") {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    const SeamProblem p = random_problem(rng);
    const Twin twin(p);
    const SeamLabels m = mask_seam(p);
    for (size_t t = 0; t < p.source.size(); ++t)
      for (int i = 0; i < p.vertex_count; ++i) CHECK(m.source[t][i] == (twin.fixed(int(t), i) >= 0 ? twin.fixed(int(t), i) : 1));
    CHECK(std::abs(m.cut_cost - twin.cost(m.source)) <= 1e-9 * (1 + m.cut_cost));
    CHECK(m.cut_cost >= solve_seam(p).cut_cost - 1e-9 * (1 + m.cut_cost));
  }
}

TEST_CASE("inconsistent seam problems are Errors naming the problem") {
  SeamProblem p;
  p.vertex_count = 3;
  p.edges = {{0, 1}, {1, 2}};
  p.source = p.target = {{cv::Vec3f(), cv::Vec3f(), cv::Vec3f()}};
  p.active = {{1, 1, 1}};
  p.target_hard = {0};
  p.source_hard = {{2}};
  CHECK_NOTHROW(solve_seam(p));
  auto bad = p;
  bad.active[0].pop_back();
  CHECK_THROWS_WITH(solve_seam(bad), Catch::Contains("seam problem: frame 0"));
  bad = p;
  bad.edges.push_back({1, 3});
  CHECK_THROWS_WITH(solve_seam(bad), Catch::Contains("seam problem: edges holds vertex 3"));
  bad = p;
  bad.source_hard = {{0}};
  CHECK_THROWS_WITH(solve_seam(bad), Catch::Contains("both source and target"));
  bad = p;
  bad.source_hard = {{2}, {2}};
  CHECK_THROWS_AS(solve_seam(bad), Error);
  bad = p;
  bad.epsilon = 0;
  CHECK_THROWS_WITH(solve_seam(bad), Catch::Contains("epsilon"));
}
