// Vertex masks for partial replacement (§5): named regions, painted masks,
// their boundary loops and cores.
#include <algorithm>
#include <cmath>
#include <deque>
#include <map>
#include <set>

#include "pipeline/align/align.h"
#include "pipeline/common/error.h"

namespace facebooth {

namespace {

using Mask = std::vector<uint8_t>;

std::vector<std::vector<int32_t>> neighbours(const Topology& topo, size_t k) {
  std::vector<std::set<int32_t>> n(k);
  for (const auto& t : topo.triangles)
    for (int i = 0; i < 3; ++i) {
      n[static_cast<size_t>(t[i])].insert(t[(i + 1) % 3]);
      n[static_cast<size_t>(t[(i + 1) % 3])].insert(t[i]);
    }
  std::vector<std::vector<int32_t>> out(k);
  for (size_t v = 0; v < k; ++v) out[v].assign(n[v].begin(), n[v].end());
  return out;
}

// K: the "face" region lists every vertex (annotate()); triangles as a fallback.
size_t vertex_count(const Topology& topo) {
  int32_t k = 0;
  for (const auto& t : topo.triangles)
    for (int32_t v : t) k = std::max(k, v + 1);
  if (const auto it = topo.regions.find("face"); it != topo.regions.end())
    for (int32_t v : it->second) k = std::max(k, v + 1);
  return static_cast<size_t>(k);
}

void check_size(const Topology& topo, const Mask& mask) {
  if (mask.size() != vertex_count(topo))
    throw Error("mask", "has " + std::to_string(mask.size()) + " vertices, the topology " +
                            std::to_string(vertex_count(topo)));
}

bool full(const std::array<int32_t, 3>& t, const Mask& m) {
  return m[static_cast<size_t>(t[0])] && m[static_cast<size_t>(t[1])] && m[static_cast<size_t>(t[2])];
}

// Directed boundary edges a→b of the fully masked triangles (winding order).
std::multimap<int32_t, int32_t> boundary_edges(const Topology& topo, const Mask& m) {
  std::set<std::pair<int32_t, int32_t>> edges;
  for (const auto& t : topo.triangles)
    if (full(t, m))
      for (int i = 0; i < 3; ++i) edges.insert({t[i], t[(i + 1) % 3]});
  std::multimap<int32_t, int32_t> out;
  for (const auto& [a, b] : edges)
    if (!edges.count({b, a})) out.insert({a, b});
  return out;
}

// Makes a vertex set a closed region (see the contract in align.h).
Mask close_mask(const Topology& topo, Mask m) {
  const size_t k = m.size();
  const auto nb = neighbours(topo, k);
  // One majority pass smooths the boundary: fill notches (≥ 3/4 of the
  // neighbours masked), cut spikes (≤ 1/3 masked). Mesh-border vertices
  // have half a ring, so they only follow the rule for filling.
  {
    const Mask before = m;
    for (size_t v = 0; v < k; ++v) {
      if (nb[v].empty()) continue;
      size_t in = 0;
      for (int32_t u : nb[v]) in += before[static_cast<size_t>(u)];
      if (!before[v] && 4 * in >= 3 * nb[v].size()) m[v] = 1;
      if (before[v] && 3 * in <= nb[v].size()) m[v] = 0;
    }
  }
  // Fill holes of at most 3 vertices: unmasked components with every neighbour masked.
  std::vector<uint8_t> seen(k, 0);
  for (size_t v = 0; v < k; ++v) {
    if (m[v] || seen[v]) continue;
    std::vector<size_t> comp{v};
    seen[v] = 1;
    for (size_t i = 0; i < comp.size(); ++i)  // the whole component, so no vertex of it is judged twice
      for (int32_t u : nb[comp[i]])
        if (!m[static_cast<size_t>(u)] && !seen[static_cast<size_t>(u)]) {
          seen[static_cast<size_t>(u)] = 1;
          comp.push_back(static_cast<size_t>(u));
        }
    if (comp.size() > 3) continue;
    const bool on_mesh_border =
        std::any_of(comp.begin(), comp.end(), [&](size_t c) {
          return std::find(topo.boundary_loop.begin(), topo.boundary_loop.end(), static_cast<int32_t>(c)) !=
                 topo.boundary_loop.end();
        });
    if (!on_mesh_border)
      for (size_t c : comp) m[c] = 1;
  }
  // Drop vertices on no fully masked triangle, then pinch vertices (two
  // boundary edges leaving one vertex), until nothing changes.
  for (bool changed = true; changed;) {
    changed = false;
    std::vector<uint8_t> on_full(k, 0);
    for (const auto& t : topo.triangles)
      if (full(t, m))
        for (int32_t v : t) on_full[static_cast<size_t>(v)] = 1;
    for (size_t v = 0; v < k; ++v)
      if (m[v] && !on_full[v]) m[v] = 0, changed = true;
    if (changed) continue;
    const auto edges = boundary_edges(topo, m);
    for (auto it = edges.begin(); it != edges.end(); it = edges.upper_bound(it->first))
      if (edges.count(it->first) > 1) m[static_cast<size_t>(it->first)] = 0, changed = true;
  }
  return m;
}

}  // namespace

std::vector<uint8_t> region_mask(const Topology& topo, const std::string& name) {
  const auto it = topo.regions.find(name);
  if (it == topo.regions.end()) {
    std::string known;
    for (const auto& [n, unused] : topo.regions) known += (known.empty() ? "" : ", ") + n;
    throw Error("mask \"" + name + "\"", "unknown region (the model has: " + known + ")");
  }
  Mask m(vertex_count(topo), 0);
  for (int32_t v : it->second)
    if (v >= 0 && static_cast<size_t>(v) < m.size()) m[static_cast<size_t>(v)] = 1;
  return close_mask(topo, std::move(m));
}

std::vector<uint8_t> painted_mask(const Topology& topo, const cv::Mat& painted, const Eigen::Matrix2Xf& xy,
                                  const std::vector<uint8_t>& visible) {
  const size_t k = vertex_count(topo);
  if (static_cast<size_t>(xy.cols()) != k || visible.size() != k)
    throw Error("painted mask", "vertex positions do not match the topology (" + std::to_string(xy.cols()) + " vs " +
                                    std::to_string(k) + ")");
  if (painted.empty()) throw Error("painted mask", "image is empty");
  std::vector<cv::Mat> planes;
  cv::split(painted, planes);
  cv::Mat any = planes[0] != 0;
  for (size_t i = 1; i < planes.size(); ++i) any |= planes[i] != 0;
  Mask m(k, 0);
  for (size_t v = 0; v < k; ++v) {
    if (!visible[v]) continue;
    const int x = static_cast<int>(std::lround(xy(0, static_cast<Eigen::Index>(v))));
    const int y = static_cast<int>(std::lround(xy(1, static_cast<Eigen::Index>(v))));
    if (x >= 0 && y >= 0 && x < any.cols && y < any.rows && any.at<uint8_t>(y, x)) m[v] = 1;
  }
  return close_mask(topo, std::move(m));
}

std::vector<int32_t> mask_boundary(const Topology& topo, const std::vector<uint8_t>& mask) {
  check_size(topo, mask);
  auto edges = boundary_edges(topo, mask);
  std::vector<std::vector<int32_t>> loops;
  while (!edges.empty()) {
    std::vector<int32_t> loop;
    auto it = edges.begin();
    const int32_t start = it->first;
    int32_t v = start;
    do {
      loop.push_back(v);
      const int32_t next = it->second;
      edges.erase(it);
      v = next;
      it = edges.find(v);
    } while (v != start && it != edges.end());
    loops.push_back(std::move(loop));
  }
  std::stable_sort(loops.begin(), loops.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
  std::vector<int32_t> out;
  for (const auto& l : loops) out.insert(out.end(), l.begin(), l.end());
  return out;
}

std::vector<int32_t> mask_core(const Topology& topo, const std::vector<uint8_t>& mask, int rings_inside) {
  check_size(topo, mask);
  const size_t k = mask.size();
  const auto nb = neighbours(topo, k);
  // Breadth-first distance (in edges) from the boundary, inside the mask.
  std::vector<int> dist(k, -1);
  std::deque<int32_t> queue;
  for (int32_t v : mask_boundary(topo, mask))
    if (dist[static_cast<size_t>(v)] < 0) dist[static_cast<size_t>(v)] = 0, queue.push_back(v);
  // Masked vertices next to unmasked ones that the boundary trace missed (unclosed masks).
  for (size_t v = 0; v < k; ++v)
    if (mask[v] && dist[v] < 0)
      for (int32_t u : nb[v])
        if (!mask[static_cast<size_t>(u)]) {
          dist[v] = 0, queue.push_back(static_cast<int32_t>(v));
          break;
        }
  while (!queue.empty()) {
    const int32_t v = queue.front();
    queue.pop_front();
    for (int32_t u : nb[static_cast<size_t>(v)])
      if (mask[static_cast<size_t>(u)] && dist[static_cast<size_t>(u)] < 0) {
        dist[static_cast<size_t>(u)] = dist[static_cast<size_t>(v)] + 1;
        queue.push_back(u);
      }
  }
  int deepest = 0;
  for (size_t v = 0; v < k; ++v)
    if (mask[v]) deepest = std::max(deepest, dist[v]);  // unreached (no boundary at all) = −1: never deepest
  const int need = std::max(1, std::min(rings_inside, deepest));
  std::vector<int32_t> core;
  for (size_t v = 0; v < k; ++v)
    if (mask[v] && dist[v] >= need) core.push_back(static_cast<int32_t>(v));
  return core;
}

}  // namespace facebooth
