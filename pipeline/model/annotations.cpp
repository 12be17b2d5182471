// Topology annotations shared by both scan-set sources: boundary loops, hole
// filling, the inner-lip loop and the named regions (partial masks, §5).
#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>
#include <set>

#include "pipeline/common/error.h"
#include "pipeline/model/boundary.h"
#include "pipeline/model/model.h"

namespace facebooth {

// (boundary.h)
std::vector<std::vector<int32_t>> boundary_loops(const std::vector<std::array<int32_t, 3>>& tris) {
  std::set<std::pair<int32_t, int32_t>> edges;
  for (const auto& t : tris)
    for (int k = 0; k < 3; ++k) edges.insert({t[k], t[(k + 1) % 3]});
  std::map<int32_t, int32_t> next;
  for (const auto& [a, b] : edges)
    if (!edges.count({b, a})) {
      if (next.count(a)) throw Error("mesh", "non-manifold boundary at vertex " + std::to_string(a));
      next[a] = b;
    }
  std::vector<std::vector<int32_t>> loops;
  std::set<int32_t> seen;
  for (const auto& [start, unused] : next) {
    (void)unused;
    if (seen.count(start)) continue;
    std::vector<int32_t> loop;
    int32_t v = start;
    while (!seen.count(v)) {
      seen.insert(v);
      loop.push_back(v);
      auto it = next.find(v);
      if (it == next.end()) throw Error("mesh", "open boundary at vertex " + std::to_string(v));
      v = it->second;
    }
    loops.push_back(loop);
  }
  return loops;
}

namespace {

using Loop = std::vector<int32_t>;

Eigen::Vector3f vertex(const ScanSet& s, int col, int v) { return s.data.block<3, 1>(3 * v, col); }


double perimeter(const ScanSet& s, const Loop& loop) {
  double p = 0;
  for (size_t i = 0; i < loop.size(); ++i)
    p += (vertex(s, 0, loop[i]) - vertex(s, 0, loop[(i + 1) % loop.size()])).norm();
  return p;
}

// Adds a vertex at the mean of `loop` in every scan and fans the hole shut.
int32_t fill_hole(ScanSet& s, const Loop& loop) {
  const int32_t c = s.vertex_count++;
  Eigen::MatrixXf grown(3 * s.vertex_count, s.data.cols());
  grown.topRows(s.data.rows()) = s.data;
  grown.bottomRows<3>().setZero();
  for (int32_t v : loop) grown.bottomRows<3>() += s.data.middleRows<3>(3 * v);
  grown.bottomRows<3>() /= static_cast<float>(loop.size());
  s.data = std::move(grown);
  // Boundary edge a→b belongs to a triangle wound a→b, so the fill runs b→a.
  for (size_t i = 0; i < loop.size(); ++i)
    s.topology.triangles.push_back({loop[(i + 1) % loop.size()], loop[i], c});
  return c;
}

std::vector<cv::Point2f> hull_of(const std::vector<cv::Point2f>& pts) {
  std::vector<cv::Point2f> h;
  cv::convexHull(pts, h);
  return h;
}

std::vector<cv::Point2f> scaled(const std::vector<cv::Point2f>& pts, cv::Point2f c, float k) {
  std::vector<cv::Point2f> out;
  for (const auto& p : pts) out.push_back(c + (p - c) * k);
  return out;
}

cv::Point2f centroid(const std::vector<cv::Point2f>& pts) {
  cv::Point2f c(0, 0);
  for (const auto& p : pts) c += p;
  return c * (1.0f / static_cast<float>(pts.size()));
}

}  // namespace

void annotate(ScanSet& s, const std::vector<int32_t>& inner_lip_hint) {
  Topology& topo = s.topology;
  auto pos2 = [&](int32_t v) {
    const Eigen::Vector3f p = vertex(s, 0, v);
    return cv::Point2f(p.x(), p.y());
  };
  std::vector<cv::Point2f> lm(68);
  for (int i = 0; i < 68; ++i) lm[i] = pos2(topo.landmarks[i]);

  // Outer boundary = the longest loop; every other loop is a hole (eyes, mouth).
  std::vector<Loop> loops = boundary_loops(topo.triangles);
  if (loops.empty()) throw Error(s.source, "mesh has no boundary");
  std::sort(loops.begin(), loops.end(), [&](const Loop& a, const Loop& b) { return perimeter(s, a) > perimeter(s, b); });
  topo.boundary_loop = loops[0];

  // The mouth hole, if any: the hole whose centre is nearest the inner-lip landmarks.
  std::vector<cv::Point2f> inner(lm.begin() + 60, lm.end());
  const cv::Point2f mouth_c = centroid(inner);
  int mouth_hole = -1;
  double best = 1e30;
  const double mouth_w = cv::norm(lm[54] - lm[48]);
  for (size_t i = 1; i < loops.size(); ++i) {
    std::vector<cv::Point2f> pts;
    for (int32_t v : loops[i]) pts.push_back(pos2(v));
    const double d = cv::norm(centroid(pts) - mouth_c);
    if (d < best && d < 0.25 * mouth_w) best = d, mouth_hole = static_cast<int>(i);
  }
  Loop lip = mouth_hole >= 0 ? loops[mouth_hole] : inner_lip_hint;
  if (lip.size() < 6) throw Error(s.source, "cannot find the inner-lip loop (no mouth hole and no hint)");
  // Order: start at the right inner corner (landmark 60), go along the upper lip first.
  auto nearest_on = [&](const Loop& l, cv::Point2f p) {
    size_t bi = 0;
    double bd = 1e30;
    for (size_t i = 0; i < l.size(); ++i)
      if (double d = cv::norm(pos2(l[i]) - p); d < bd) bd = d, bi = i;
    return bi;
  };
  if (mouth_hole >= 0) {
    const size_t start = nearest_on(lip, lm[60]);
    std::rotate(lip.begin(), lip.begin() + static_cast<long>(start), lip.end());
    if (pos2(lip[1]).y < pos2(lip.back()).y) std::reverse(lip.begin() + 1, lip.end());
  }
  topo.inner_lip_loop = lip;
  topo.lower_lip_centre = lip[nearest_on(lip, lm[66])];

  topo.hole_centres.clear();
  for (size_t i = 1; i < loops.size(); ++i) topo.hole_centres.push_back(fill_hole(s, loops[i]));

  // Regions, decided on the first scan's (x, y): convex hulls around landmark groups.
  auto group = [&](int a, int b) { return std::vector<cv::Point2f>(lm.begin() + a, lm.begin() + b + 1); };
  std::map<std::string, std::vector<std::vector<cv::Point2f>>> polys;
  for (int side = 0; side < 2; ++side) {
    const auto eye = group(36 + 6 * side, 41 + 6 * side);
    const auto brow = group(17 + 5 * side, 21 + 5 * side);
    const cv::Point2f c = centroid(eye);
    std::vector<cv::Point2f> pts = scaled(eye, c, 1.9f);
    for (const auto& p : scaled(brow, c, 1.25f)) pts.push_back(p);
    polys["eyes"].push_back(hull_of(pts));
  }
  {
    auto nose = group(27, 35);
    std::vector<cv::Point2f> pts = scaled(nose, centroid(nose), 1.3f);
    pts.push_back(lm[39]);
    pts.push_back(lm[42]);
    polys["eyes-nose"] = polys["eyes"];
    polys["eyes-nose"].push_back(hull_of(pts));
  }
  {
    const auto lips = group(48, 59);
    const cv::Point2f c = centroid(lips);
    std::vector<cv::Point2f> pts = scaled(lips, c, 1.6f);
    for (int i = 31; i <= 35; ++i) pts.push_back(lm[i]);
    for (int i = 6; i <= 10; ++i) pts.push_back(c + (lm[i] - c) * 0.7f);
    polys["mouth"].push_back(hull_of(pts));
  }
  topo.regions.clear();
  for (int32_t v = 0; v < s.vertex_count; ++v) topo.regions["face"].push_back(v);
  for (const auto& [name, list] : polys) {
    auto& out = topo.regions[name];
    for (int32_t v = 0; v < s.vertex_count; ++v) {
      const cv::Point2f p = pos2(v);
      for (const auto& poly : list)
        if (cv::pointPolygonTest(poly, p, false) >= 0) {
          out.push_back(v);
          break;
        }
    }
  }
}

}  // namespace facebooth
