// seam_loops and seam_mask on a flat grid mesh, where every area is known:
// several components, a hole, a pinch vertex, and random blobs checked with
// Green's theorem (the loops' signed areas add up to the source triangles').
#include <catch2/catch.hpp>
#include <random>
#include <set>

#include "pipeline/seam/seam.h"
#include "seam_test_util.h"

using namespace facebooth;
using namespace facebooth::test;

namespace {

constexpr int N = 16;  // N × N vertices, vertex r·N + c at (x, y) = (c, r)

Topology grid() {
  Topology t;
  for (int r = 0; r + 1 < N; ++r)
    for (int c = 0; c + 1 < N; ++c) {
      const int v00 = r * N + c, v10 = v00 + 1, v01 = v00 + N, v11 = v01 + 1;
      t.triangles.push_back({v00, v10, v11});  // counter-clockwise with y up
      t.triangles.push_back({v00, v11, v01});
    }
  return t;
}

std::vector<uint8_t> blocks(std::initializer_list<std::array<int, 4>> rects) {  // r0, r1, c0, c1 inclusive
  std::vector<uint8_t> l(N * N, 0);
  for (const auto& b : rects)
    for (int r = b[0]; r <= b[1]; ++r)
      for (int c = b[2]; c <= b[3]; ++c) l[r * N + c] = 1;
  return l;
}

double signed_area(const std::vector<int32_t>& loop) {
  double a = 0;
  for (size_t k = 0; k < loop.size(); ++k) {
    const int p = loop[k], q = loop[(k + 1) % loop.size()];
    a += double(p % N) * (q / N) - double(q % N) * (p / N);
  }
  return a / 2;
}

}  // namespace

TEST_CASE("seam loops: two components and a hole, outer boundaries first, holes clockwise") {
  const Topology t = grid();
  auto l = blocks({{1, 8, 1, 8}, {11, 13, 11, 13}});
  for (int r = 4; r <= 5; ++r)
    for (int c = 4; c <= 5; ++c) l[r * N + c] = 0;  // 2 × 2 target vertices: a hole
  const auto loops = seam_loops(t, l);
  REQUIRE(loops.size() == 3);
  CHECK(signed_area(loops[0]) == Approx(49));  // 7 × 7 cells, counter-clockwise
  CHECK(signed_area(loops[1]) == Approx(4));
  CHECK(signed_area(loops[2]) == Approx(-8));  // the hole (16 triangles touch its 4 vertices), clockwise
  CHECK(loops[0].size() == 28);
  CHECK(loops[1].size() == 8);
  CHECK(loops[2].size() == 10);
  const LoopCheck c = check_loops(t, l);
  CHECK(c.bad == 0);
  CHECK(c.loop_edges == c.boundary_edges);
}

TEST_CASE("seam loops: regions touching at one vertex get a loop each") {
  const Topology t = grid();
  const auto l = blocks({{2, 4, 2, 4}, {4, 6, 0, 2}});  // they share vertex (4, 2)
  const auto loops = seam_loops(t, l);
  REQUIRE(loops.size() == 2);
  for (const auto& loop : loops) {
    CHECK(loop.size() == 8);
    CHECK(std::set<int32_t>(loop.begin(), loop.end()).size() == 8);  // no vertex twice
    CHECK(signed_area(loop) == Approx(4));
    CHECK(std::count(loop.begin(), loop.end(), 4 * N + 2) == 1);
  }
  // A lone source vertex has no triangle: no loop, nothing in the mask.
  std::vector<uint8_t> lone(N * N, 0);
  lone[5 * N + 5] = 1;
  CHECK(seam_loops(t, lone).empty());
  Eigen::Matrix2Xf xy(2, N * N);
  for (int v = 0; v < N * N; ++v) xy.col(v) << 10.0f * (v % N), 10.0f * (v / N);
  CHECK(cv::countNonZero(seam_mask(t, xy, lone, {N * 10, N * 10})) == 0);
  // The 7 × 7-cell block at 10 px a cell: 4900 px² of triangles.
  const int px = cv::countNonZero(seam_mask(t, xy, blocks({{1, 8, 1, 8}}), {N * 10, N * 10}));
  INFO("mask pixels of a 70 × 70 px square: " << px);
  CHECK(px >= 4900);
  CHECK(px <= 71 * 71);
}

TEST_CASE("seam loops of 300 random blobs: valid, every boundary edge once, Green's theorem holds") {
  const Topology t = grid();
  std::mt19937 rng(42);
  std::uniform_int_distribution<int> pos(0, N - 1), rad(1, 4);
  int most_loops = 0, with_holes = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<uint8_t> l(N * N, 0);
    if (trial % 3 == 0) {  // a ring: a disc with a smaller disc taken out
      const int r0 = 5 + pos(rng) / 3, c0 = 5 + pos(rng) / 3;
      for (int r = 0; r < N; ++r)
        for (int c = 0; c < N; ++c) {
          const int d2 = (r - r0) * (r - r0) + (c - c0) * (c - c0);
          l[r * N + c] = d2 <= 25 && d2 > 4;
        }
    }
    const int blobs = 1 + trial % 5;
    for (int b = 0; b < blobs; ++b) {
      const int r0 = pos(rng), c0 = pos(rng), rr = rad(rng);
      for (int r = 0; r < N; ++r)
        for (int c = 0; c < N; ++c)
          if ((r - r0) * (r - r0) + (c - c0) * (c - c0) <= rr * rr) l[r * N + c] ^= 1;  // xor makes holes
    }
    const LoopCheck c = check_loops(t, l);
    double loops_area = 0, tri_area = 0;
    const auto loops = seam_loops(t, l);
    bool hole_seen = false, order_ok = true;
    for (const auto& loop : loops) {
      const double a = signed_area(loop);
      loops_area += a;
      if (a < 0) hole_seen = true;
      else if (hole_seen) order_ok = false;  // an outer loop after a hole
    }
    for (const auto& tri : t.triangles) tri_area += 0.5 * (l[tri[0]] && l[tri[1]] && l[tri[2]]);
    INFO("trial " << trial << ": loops " << c.loops << ", bad " << c.bad << ", loop edges " << c.loop_edges
                  << " of " << c.boundary_edges << ", areas " << loops_area << " vs " << tri_area);
    CHECK(c.bad == 0);
    CHECK(c.loop_edges == c.boundary_edges);
    CHECK(loops_area == Approx(tri_area).margin(1e-9));
    CHECK(order_ok);
    most_loops = std::max(most_loops, c.loops);
    with_holes += hole_seen;
  }
  INFO("most loops in one labelling " << most_loops << ", labellings with a hole " << with_holes);
  CHECK(most_loops >= 4);
  CHECK(with_holes >= 10);
}
