// From labels to geometry: mesh edges, the seam polygons of a frame (the
// boundary of the union of source triangles), its image-space mask and the
// Fig. 5 debug picture.
#include <algorithm>
#include <cmath>
#include <string>
#include <unordered_map>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/seam/seam.h"

namespace facebooth {
namespace {

uint64_t key(int32_t a, int32_t b) { return (uint64_t(uint32_t(a)) << 32) | uint32_t(b); }

void check_topology(const Topology& topo, size_t k, const char* what) {
  for (const auto& t : topo.triangles)
    for (int32_t v : t)
      if (v < 0 || size_t(v) >= k)
        throw Error(what, "triangle vertex " + std::to_string(v) + " outside the " + std::to_string(k) + " labels");
}

// Directed edge a → b of triangle (a, b, c), cyclic order: c, and the triangle.
struct HalfEdge {
  int32_t third;
  int32_t triangle;
};

}  // namespace

std::vector<std::array<int32_t, 2>> mesh_edges(const Topology& topo) {
  std::vector<std::array<int32_t, 2>> e;
  e.reserve(topo.triangles.size() * 3);
  for (const auto& t : topo.triangles)
    for (int s = 0; s < 3; ++s) {
      const int32_t a = t[s], b = t[(s + 1) % 3];
      e.push_back({std::min(a, b), std::max(a, b)});
    }
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  return e;
}

std::vector<std::vector<int32_t>> seam_loops(const Topology& topo, const std::vector<uint8_t>& labels) {
  check_topology(topo, labels.size(), "seam_loops");
  const auto& tris = topo.triangles;
  std::unordered_map<uint64_t, HalfEdge> half;
  half.reserve(tris.size() * 3);
  std::vector<uint8_t> full(tris.size());
  for (size_t f = 0; f < tris.size(); ++f) {
    const auto& t = tris[f];
    full[f] = labels[t[0]] && labels[t[1]] && labels[t[2]];
    for (int s = 0; s < 3; ++s) half[key(t[s], t[(s + 1) % 3])] = {t[(s + 2) % 3], int32_t(f)};
  }
  auto opposite = [&](int32_t a, int32_t b) -> const HalfEdge* {  // the triangle holding b → a
    const auto it = half.find(key(b, a));
    return it == half.end() ? nullptr : &it->second;
  };
  auto is_boundary = [&](int32_t a, int32_t b) {  // a → b lies in a source triangle, b → a does not
    const HalfEdge* o = opposite(a, b);
    return !o || !full[o->triangle];
  };

  // Components of the non-source triangles; those with a mesh-boundary edge
  // are "outside" (a loop facing one is an outer boundary, else a hole).
  std::vector<int32_t> comp(tris.size(), -1);
  std::vector<uint8_t> comp_outside;
  for (size_t f0 = 0; f0 < tris.size(); ++f0) {
    if (full[f0] || comp[f0] >= 0) continue;
    const int32_t c = int32_t(comp_outside.size());
    comp_outside.push_back(0);
    std::vector<int32_t> stack = {int32_t(f0)};
    comp[f0] = c;
    while (!stack.empty()) {
      const auto& t = tris[stack.back()];
      stack.pop_back();
      for (int s = 0; s < 3; ++s) {
        const HalfEdge* o = opposite(t[s], t[(s + 1) % 3]);
        if (!o) {
          comp_outside[c] = 1;
        } else if (!full[o->triangle] && comp[o->triangle] < 0) {
          comp[o->triangle] = c;
          stack.push_back(o->triangle);
        }
      }
    }
  }

  // Boundary half-edges, and each one's successor: rotate around its head
  // through the source triangles (so loops of regions touching at one vertex
  // stay apart) to the next boundary half-edge.
  std::vector<std::array<int32_t, 2>> boundary;
  for (const auto& t : tris)
    if (labels[t[0]] && labels[t[1]] && labels[t[2]])
      for (int s = 0; s < 3; ++s)
        if (is_boundary(t[s], t[(s + 1) % 3])) boundary.push_back({t[s], t[(s + 1) % 3]});
  std::unordered_map<uint64_t, int32_t> index;
  index.reserve(boundary.size());
  std::unordered_multimap<int32_t, int32_t> leaving;
  for (size_t e = 0; e < boundary.size(); ++e) {
    index[key(boundary[e][0], boundary[e][1])] = int32_t(e);
    leaving.emplace(boundary[e][0], int32_t(e));
  }
  std::vector<uint8_t> used(boundary.size(), 0);
  auto successor = [&](int32_t e) -> int32_t {
    const int32_t u = boundary[e][0], v = boundary[e][1];
    int32_t w = half.at(key(u, v)).third;  // (u, v, w): its edge leaving v is v → w
    for (size_t guard = 0; guard <= tris.size(); ++guard) {
      if (is_boundary(v, w)) {
        const auto it = index.find(key(v, w));
        if (it != index.end() && !used[it->second]) return it->second;
        break;
      }
      w = opposite(v, w)->third;  // the source triangle (w, v, z) continues the fan with v → z
    }
    // Not a manifold fan: any unused boundary half-edge leaving v.
    auto [lo, hi] = leaving.equal_range(v);
    for (auto it = lo; it != hi; ++it)
      if (!used[it->second]) return it->second;
    return -1;
  };

  struct Loop {
    std::vector<int32_t> vertices;
    bool outer = false;
  };
  std::vector<Loop> loops;
  for (size_t e0 = 0; e0 < boundary.size(); ++e0) {
    if (used[e0]) continue;
    Loop loop;
    for (int32_t e = int32_t(e0); e >= 0 && !used[e]; e = successor(e)) {
      used[e] = 1;
      loop.vertices.push_back(boundary[e][0]);
      const HalfEdge* o = opposite(boundary[e][0], boundary[e][1]);
      if (!o || comp_outside[comp[o->triangle]]) loop.outer = true;
    }
    loops.push_back(std::move(loop));
  }
  std::stable_sort(loops.begin(), loops.end(), [](const Loop& a, const Loop& b) {
    if (a.outer != b.outer) return a.outer;
    return a.vertices.size() > b.vertices.size();
  });
  std::vector<std::vector<int32_t>> out;
  out.reserve(loops.size());
  for (auto& l : loops) out.push_back(std::move(l.vertices));
  return out;
}

cv::Mat seam_mask(const Topology& topo, const Eigen::Matrix2Xf& xy, const std::vector<uint8_t>& labels,
                  cv::Size size) {
  check_topology(topo, labels.size(), "seam_mask");
  if (size_t(xy.cols()) != labels.size())
    throw Error("seam_mask", std::to_string(xy.cols()) + " positions for " + std::to_string(labels.size()) + " labels");
  cv::Mat mask(size, CV_8U, cv::Scalar(0));
  constexpr int kShift = 8;  // sub-pixel vertices: 1/256 px
  for (const auto& t : topo.triangles) {
    if (!labels[t[0]] || !labels[t[1]] || !labels[t[2]]) continue;
    cv::Point p[3];
    for (int s = 0; s < 3; ++s)
      p[s] = {int(std::lround(xy(0, t[s]) * (1 << kShift))), int(std::lround(xy(1, t[s]) * (1 << kShift)))};
    cv::fillConvexPoly(mask, p, 3, cv::Scalar(255), cv::LINE_8, kShift);
  }
  return mask;
}

cv::Mat draw_seam(const cv::Mat& frame, const Topology& topo, const Eigen::Matrix2Xf& xy,
                  const std::vector<uint8_t>& active, const std::vector<uint8_t>& labels,
                  const std::vector<int32_t>& core) {
  if (frame.type() != CV_8UC3) throw Error("draw_seam", "frame is not 8-bit BGR");
  if (active.size() != labels.size()) throw Error("draw_seam", "active and labels differ in size");
  cv::Mat out = frame.clone();
  const cv::Mat region = seam_mask(topo, xy, labels, frame.size());
  cv::Mat tint(frame.size(), CV_8UC3, cv::Scalar(0, 200, 255));
  cv::Mat mixed;
  cv::addWeighted(out, 0.7, tint, 0.3, 0, mixed);
  mixed.copyTo(out, region);
  constexpr int kShift = 4;
  auto polys = [&](const std::vector<std::vector<int32_t>>& loops, const cv::Scalar& colour, int thickness) {
    for (const auto& loop : loops) {
      std::vector<cv::Point> p;
      for (int32_t v : loop)
        p.emplace_back(int(std::lround(xy(0, v) * (1 << kShift))), int(std::lround(xy(1, v) * (1 << kShift))));
      cv::polylines(out, p, true, colour, thickness, cv::LINE_AA, kShift);
    }
  };
  polys(seam_loops(topo, active), cv::Scalar(255, 64, 0), 2);  // mask boundary, blue
  polys(seam_loops(topo, labels), cv::Scalar(0, 220, 0), 2);   // the seam, green
  for (int32_t v : core)
    if (v >= 0 && v < xy.cols())
      cv::circle(out, cv::Point(int(std::lround(xy(0, v) * (1 << kShift))), int(std::lround(xy(1, v) * (1 << kShift)))),
                 2 << kShift, cv::Scalar(0, 0, 255), cv::FILLED, cv::LINE_AA, kShift);
  return out;
}

}  // namespace facebooth
