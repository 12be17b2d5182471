// Mean-value coordinates against a brute-force twin (NOTES.md's angle formula
// with atan2 and tan) and against their defining properties.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>

#include "blend_test_util.h"
#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"

using namespace facebooth;
using Poly = std::vector<Eigen::Vector2d>;

namespace {

using fbblend::area2;
using fbblend::cross;
Eigen::VectorXd twin(const Eigen::Vector2d& x, const std::vector<Poly>& loops) { return fbblend::twin_mvc(x, loops); }

// Even-odd point-in-region over all loops.
bool inside(const Eigen::Vector2d& x, const std::vector<Poly>& loops) {
  bool in = false;
  for (const auto& p : loops)
    for (size_t i = 0, j = p.size() - 1; i < p.size(); j = i++)
      if ((p[i].y() > x.y()) != (p[j].y() > x.y()) &&
          x.x() < (p[j].x() - p[i].x()) * (x.y() - p[i].y()) / (p[j].y() - p[i].y()) + p[i].x())
        in = !in;
  return in;
}

std::vector<Eigen::Vector2d> interior_points(const std::vector<Poly>& loops, int n, std::mt19937& rng) {
  Eigen::Vector2d lo(1e30, 1e30), hi(-1e30, -1e30);
  for (const auto& p : loops)
    for (const auto& v : p) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
  std::uniform_real_distribution<double> ux(lo.x(), hi.x()), uy(lo.y(), hi.y());
  std::vector<Eigen::Vector2d> pts;
  while (static_cast<int>(pts.size()) < n) {
    const Eigen::Vector2d x(ux(rng), uy(rng));
    if (inside(x, loops)) pts.push_back(x);
  }
  return pts;
}

Poly star_polygon(std::mt19937& rng, int m, double rmin, double rmax) {
  std::uniform_real_distribution<double> ua(0, 2 * M_PI), ur(rmin, rmax);
  std::vector<double> angles(static_cast<size_t>(m));
  for (auto& a : angles) a = ua(rng);
  std::sort(angles.begin(), angles.end());
  Poly p;
  for (double a : angles) {
    const double r = ur(rng);
    p.emplace_back(r * std::cos(a), r * std::sin(a));
  }
  return p;
}

// The S-shaped polygon: three bands joined right then left. Not star-shaped
// (checked below: no point sees every edge from its inner side).
Poly s_shape() {
  return {{0, 0}, {3, 0}, {3, 3}, {1, 3}, {1, 4}, {3, 4}, {3, 5}, {0, 5}, {0, 2}, {2, 2}, {2, 1}, {0, 1}};
}

std::vector<Poly> flatten(const Poly& p) { return {p}; }

double max_linear_error(const std::vector<Poly>& loops, const std::vector<Eigen::Vector2d>& pts, std::mt19937& rng) {
  std::normal_distribution<double> g(0, 1);
  const Eigen::Vector2d a(g(rng), g(rng));
  const double b = g(rng);
  std::vector<double> f;
  for (const auto& p : loops)
    for (const auto& v : p) f.push_back(a.dot(v) + b);
  double worst = 0;
  for (const auto& x : pts) {
    const Eigen::VectorXd l = mean_value_coordinates(x, loops);
    double fx = 0;
    for (Eigen::Index i = 0; i < l.size(); ++i) fx += l(i) * f[static_cast<size_t>(i)];
    worst = std::max(worst, std::abs(fx - (a.dot(x) + b)));
  }
  return worst;
}

}  // namespace

TEST_CASE("MVC equal the brute-force angle formula, sum to 1 and are positive inside convex polygons") {
  std::mt19937 rng(7);
  double worst_twin = 0, worst_sum = 0, min_weight = 1;
  for (int trial = 0; trial < 50; ++trial) {
    const Poly p = star_polygon(rng, 3 + trial % 20, 1.0, 1.0);  // on a circle: convex
    for (const auto& x : interior_points({p}, 20, rng)) {
      const Eigen::VectorXd l = mean_value_coordinates(x, p);
      worst_twin = std::max(worst_twin, (l - twin(x, {p})).cwiseAbs().maxCoeff());
      worst_sum = std::max(worst_sum, std::abs(l.sum() - 1));
      min_weight = std::min(min_weight, l.minCoeff());
    }
  }
  INFO("max |MVC − twin| = " << worst_twin << ", max |Σλ − 1| = " << worst_sum << ", min λ = " << min_weight);
  CHECK(worst_twin < 1e-9);
  CHECK(worst_sum < 1e-12);
  CHECK(min_weight > 0);
}

TEST_CASE("MVC equal the twin inside concave and non-star polygons and with holes, either winding") {
  std::mt19937 rng(8);
  double worst = 0;
  std::vector<std::vector<Poly>> shapes = {flatten(s_shape())};
  for (int i = 0; i < 20; ++i) shapes.push_back({star_polygon(rng, 5 + i, 0.3, 1.0)});
  Poly outer = {{-2, -2}, {2, -2}, {2, 2}, {-2, 2}}, hole = {{-0.5, -0.5}, {0.5, -0.5}, {0.6, 0.5}, {-0.5, 0.4}};
  shapes.push_back({outer, hole});
  Poly hole_cw(hole.rbegin(), hole.rend()), outer_cw(outer.rbegin(), outer.rend());
  shapes.push_back({outer, hole_cw});
  shapes.push_back({outer_cw, hole});
  for (const auto& loops : shapes)
    for (const auto& x : interior_points(loops, 30, rng))
      worst = std::max(worst, (mean_value_coordinates(x, loops) - twin(x, loops)).cwiseAbs().maxCoeff());
  INFO("max |MVC − twin| = " << worst);
  CHECK(worst < 1e-9);
}

TEST_CASE("the S polygon is not star-shaped (its kernel is empty)") {
  const Poly p = s_shape();  // counter-clockwise: the kernel is left of every edge
  int in_kernel = 0;
  for (int i = 0; i <= 300; ++i)
    for (int j = 0; j <= 500; ++j) {
      const Eigen::Vector2d x(i / 100.0, j / 100.0);
      bool all = true;
      for (size_t k = 0; k < p.size() && all; ++k) all = cross(p[(k + 1) % p.size()] - p[k], x - p[k]) >= 0;
      in_kernel += all;
    }
  CHECK(area2(p) > 0);
  CHECK(in_kernel == 0);
}

TEST_CASE("MVC reproduce linear functions inside convex, star-shaped, non-star and holed regions") {
  std::mt19937 rng(9);
  double convex = 0, star = 0, nonstar = 0, holed = 0;
  for (int i = 0; i < 20; ++i) {
    const Poly c = star_polygon(rng, 3 + i, 1.0, 1.0);
    convex = std::max(convex, max_linear_error({c}, interior_points({c}, 20, rng), rng));
    const Poly s = star_polygon(rng, 6 + i, 0.2, 1.0);
    star = std::max(star, max_linear_error({s}, interior_points({s}, 20, rng), rng));
  }
  const std::vector<Poly> sh = {s_shape()};
  for (int i = 0; i < 10; ++i) nonstar = std::max(nonstar, max_linear_error(sh, interior_points(sh, 50, rng), rng));
  const std::vector<Poly> ring = {star_polygon(rng, 40, 1.5, 2.0), {{-0.3, -0.3}, {0.3, -0.3}, {0, 0.4}}};
  for (int i = 0; i < 10; ++i) holed = std::max(holed, max_linear_error(ring, interior_points(ring, 50, rng), rng));
  INFO("max |Σλ f(p) − f(x)|: convex " << convex << ", star " << star << ", non-star " << nonstar << ", holed " << holed);
  CHECK(convex < 1e-9);
  CHECK(star < 1e-9);
  CHECK(nonstar < 1e-9);
  CHECK(holed < 1e-9);
}

TEST_CASE("MVC reproduce the boundary values exactly on vertices and edges, holes included") {
  std::mt19937 rng(10);
  std::uniform_real_distribution<double> ut(0.01, 0.99);
  const Poly hole = {{-0.3, -0.3}, {0.3, -0.3}, {0, 0.4}};
  const std::vector<std::vector<Poly>> shapes = {{s_shape()}, {star_polygon(rng, 30, 0.3, 1.0)},
                                                 {star_polygon(rng, 25, 1.5, 2.0), hole}};
  double worst = 0;
  for (const auto& loops : shapes) {
    Eigen::Index base = 0;
    for (const auto& p : loops) {
      const size_t m = p.size();
      for (size_t i = 0; i < m; ++i) {
        Eigen::VectorXd on_vertex = mean_value_coordinates(p[i], loops);
        on_vertex(base + static_cast<Eigen::Index>(i)) -= 1;
        worst = std::max(worst, on_vertex.cwiseAbs().maxCoeff());
        const double t = ut(rng);
        const Eigen::Vector2d x = (1 - t) * p[i] + t * p[(i + 1) % m];
        Eigen::VectorXd on_edge = mean_value_coordinates(x, loops);
        on_edge(base + static_cast<Eigen::Index>(i)) -= 1 - t;
        on_edge(base + static_cast<Eigen::Index>((i + 1) % m)) -= t;
        worst = std::max(worst, on_edge.cwiseAbs().maxCoeff());
      }
      base += static_cast<Eigen::Index>(m);
    }
  }
  INFO("max weight error on the boundary: " << worst);
  CHECK(worst < 1e-9);
}

TEST_CASE("MVC stay accurate a hair's breadth from an edge and at pixel scale") {
  // 1e-7 px from an edge of a 300 px polygon the weights are within 1e-6 of the edge's interpolation.
  std::mt19937 rng(11);
  Poly p = star_polygon(rng, 60, 100, 150);
  for (auto& v : p) v += Eigen::Vector2d(320, 240);
  const Eigen::Vector2d a = p[5], b = p[6], n = Eigen::Vector2d(-(b - a).y(), (b - a).x()).normalized();
  const Eigen::Vector2d x = 0.3 * a + 0.7 * b + 1e-7 * n * (area2(p) > 0 ? 1 : -1);
  const Eigen::VectorXd l = mean_value_coordinates(x, p);
  CHECK(std::abs(l(5) - 0.3) < 1e-6);
  CHECK(std::abs(l(6) - 0.7) < 1e-6);
  CHECK(std::abs(l.sum() - 1) < 1e-12);
}

TEST_CASE("MVC reject degenerate input with a one-line error") {
  CHECK_THROWS_AS(mean_value_coordinates(Eigen::Vector2d(0, 0), Poly{{0, 0}, {1, 0}}), Error);
  CHECK_THROWS_AS(mean_value_coordinates(Eigen::Vector2d(0.5, 0.5), Poly{{0, 0}, {1, 1}, {2, 2}}), Error);
  CHECK_THROWS_AS(mean_value_coordinates(Eigen::Vector2d(0, 0), std::vector<Poly>{}), Error);
}
