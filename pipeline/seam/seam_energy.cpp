// The Eq. 7–8 energy: validation, fixed labels, weighted edges and λ.
#include "pipeline/seam/seam_energy.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "pipeline/common/error.h"

namespace facebooth::seam_detail {
namespace {

Error problem_error(const std::string& what) { return Error("seam problem", what); }

double dist(const cv::Vec3f& a, const cv::Vec3f& b) {
  const double d0 = a[0] - b[0], d1 = a[1] - b[1], d2 = a[2] - b[2];
  return std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
}

void check_vertex(int32_t v, int k, const char* list) {
  if (v < 0 || v >= k)
    throw problem_error(std::string(list) + " holds vertex " + std::to_string(v) + ", outside 0.." +
                        std::to_string(k - 1));
}

}  // namespace

void validate(const SeamProblem& p) {
  const int k = p.vertex_count;
  if (k <= 0) throw problem_error("vertex_count is " + std::to_string(k));
  const size_t t = p.source.size();
  if (t == 0) throw problem_error("no frames");
  if (p.target.size() != t || p.active.size() != t)
    throw problem_error("source, target and active hold " + std::to_string(t) + ", " +
                        std::to_string(p.target.size()) + " and " + std::to_string(p.active.size()) + " frames");
  for (size_t f = 0; f < t; ++f)
    if (p.source[f].size() != size_t(k) || p.target[f].size() != size_t(k) || p.active[f].size() != size_t(k))
      throw problem_error("frame " + std::to_string(f) + " does not hold " + std::to_string(k) +
                          " values in each of source, target and active");
  for (const auto& e : p.edges) {
    check_vertex(e[0], k, "edges");
    check_vertex(e[1], k, "edges");
    if (e[0] == e[1]) throw problem_error("edge joins vertex " + std::to_string(e[0]) + " to itself");
  }
  if (p.source_hard.size() != 0 && p.source_hard.size() != 1 && p.source_hard.size() != t)
    throw problem_error("source_hard holds " + std::to_string(p.source_hard.size()) + " lists for " +
                        std::to_string(t) + " frames (need 1 or one a frame)");
  std::vector<uint8_t> is_target(k, 0);
  for (int32_t v : p.target_hard) {
    check_vertex(v, k, "target_hard");
    is_target[v] = 1;
  }
  for (size_t f = 0; f < p.source_hard.size(); ++f)
    for (int32_t v : p.source_hard[f]) {
      check_vertex(v, k, "source_hard");
      if (is_target[v])
        throw problem_error("vertex " + std::to_string(v) + " is hard-labelled both source and target");
    }
  if (!(p.epsilon > 0) || !std::isfinite(p.epsilon)) throw problem_error("epsilon must be > 0");
  if (!(p.lambda >= 0) || !std::isfinite(p.lambda)) throw problem_error("lambda must be >= 0");
  if (!p.first_frame_labels.empty() && p.first_frame_labels.size() != size_t(k))
    throw problem_error("first_frame_labels holds " + std::to_string(p.first_frame_labels.size()) + " labels, not " +
                        std::to_string(k));
}

std::vector<std::array<int32_t, 2>> unique_edges(const SeamProblem& p) {
  std::vector<std::array<int32_t, 2>> e;
  e.reserve(p.edges.size());
  for (const auto& x : p.edges) e.push_back({std::min(x[0], x[1]), std::max(x[0], x[1])});
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  return e;
}

Energy build_energy(const SeamProblem& p) {
  validate(p);
  Energy en;
  const int k = p.vertex_count, frames = static_cast<int>(p.source.size());
  en.frames = frames;
  en.vertices = k;
  en.fixed.assign(size_t(frames) * k, kFree);
  for (int t = 0; t < frames; ++t) {
    uint8_t* fx = &en.fixed[size_t(t) * k];
    if (!p.source_hard.empty())
      for (int32_t v : p.source_hard[p.source_hard.size() == 1 ? 0 : t]) fx[v] = kSource;
    for (int32_t v : p.target_hard) fx[v] = kTarget;
    for (int i = 0; i < k; ++i)
      if (!p.active[t][i]) fx[i] = kTarget;  // outside or hidden wins over the core
  }
  for (size_t i = 0; i < p.first_frame_labels.size(); ++i) en.fixed[i] = p.first_frame_labels[i] ? kSource : kTarget;

  // ‖S − T‖ per vertex-frame: each spatial weight (Eq. 7) is a sum of two.
  std::vector<double> d(size_t(frames) * k);
  for (int t = 0; t < frames; ++t)
    for (int i = 0; i < k; ++i) d[size_t(t) * k + i] = dist(p.source[t][i], p.target[t][i]);

  const auto edges = unique_edges(p);
  en.edges.reserve(edges.size() * frames + (p.temporal ? size_t(frames) * k : 0));
  for (int t = 0; t < frames; ++t) {
    const int32_t base = t * k;
    for (const auto& e : edges) {
      if (!p.active[t][e[0]] && !p.active[t][e[1]]) continue;
      const double w = d[base + e[0]] + d[base + e[1]];
      en.edges.push_back({base + e[0], base + e[1], w});
      en.spatial_sum += w;
    }
  }
  const size_t n_spatial = en.edges.size();
  if (p.temporal)
    for (int t = 0; t + 1 < frames; ++t)
      for (int i = 0; i < k; ++i) {
        if (!p.active[t][i] || !p.active[t + 1][i]) continue;
        const double w = 1.0 / (dist(p.source[t][i], p.source[t + 1][i]) + p.epsilon) +
                         1.0 / (dist(p.target[t][i], p.target[t + 1][i]) + p.epsilon);  // Eq. 8
        en.edges.push_back({t * k + i, (t + 1) * k + i, w});
        en.temporal_sum += w;
      }
  if (en.edges.size() > n_spatial) {
    en.lambda = p.lambda > 0 ? p.lambda : (en.temporal_sum > 0 ? en.spatial_sum / en.temporal_sum : 0);
    for (size_t e = n_spatial; e < en.edges.size(); ++e) en.edges[e].w *= en.lambda;
  }
  return en;
}

double cut_cost(const Energy& en, const std::vector<uint8_t>& flat) {
  double c = 0;
  for (const auto& e : en.edges)
    if (flat[e.a] != flat[e.b]) c += e.w;
  return c;
}

std::vector<uint8_t> flatten(const Energy& en, const std::vector<std::vector<uint8_t>>& labels) {
  const size_t k = en.vertices;
  if (labels.size() != size_t(en.frames))
    throw problem_error("labels hold " + std::to_string(labels.size()) + " frames, the problem " +
                        std::to_string(en.frames));
  std::vector<uint8_t> flat(en.fixed.size());
  for (size_t t = 0; t < labels.size(); ++t) {
    if (labels[t].size() != k) throw problem_error("labels of frame " + std::to_string(t) + " are not K values");
    for (size_t i = 0; i < k; ++i) {
      const uint8_t fx = en.fixed[t * k + i];
      flat[t * k + i] = fx == kFree ? (labels[t][i] ? 1 : 0) : (fx == kSource ? 1 : 0);
    }
  }
  return flat;
}

std::vector<std::vector<uint8_t>> unflatten(const Energy& en, const std::vector<uint8_t>& flat) {
  std::vector<std::vector<uint8_t>> out(en.frames);
  for (int t = 0; t < en.frames; ++t)
    out[t].assign(flat.begin() + size_t(t) * en.vertices, flat.begin() + size_t(t + 1) * en.vertices);
  return out;
}

}  // namespace facebooth::seam_detail
