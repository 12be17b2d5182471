// Mesh-centric membrane blending (§6 "Compositing", Farbman et al. 2009): the
// membrane is evaluated with MVC at the region's mesh vertices only, then
// rasterised across the triangles, so the cost is O(region vertices × seam
// vertices + region pixels), not O(pixels × seam vertices).
#include <algorithm>
#include <cmath>
#include <string>
#include <unordered_map>
#include <unordered_set>

#include <opencv2/imgproc.hpp>

#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"

namespace facebooth {
namespace {

uint64_t edge_key(int32_t u, int32_t v) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(u)) << 32) | static_cast<uint32_t>(v);
}

// Bilinear sample of a CV_8UC3 image, coordinates clamped to the frame.
Eigen::Vector3d sample(const cv::Mat& img, double x, double y) {
  x = std::clamp(x, 0.0, img.cols - 1.0);
  y = std::clamp(y, 0.0, img.rows - 1.0);
  const int x0 = std::max(0, std::min(static_cast<int>(x), img.cols - 2));
  const int y0 = std::max(0, std::min(static_cast<int>(y), img.rows - 2));
  const int x1 = std::min(x0 + 1, img.cols - 1), y1 = std::min(y0 + 1, img.rows - 1);
  const double fx = x - x0, fy = y - y0;
  const auto& a = img.at<cv::Vec3b>(y0, x0);
  const auto& b = img.at<cv::Vec3b>(y0, x1);
  const auto& c = img.at<cv::Vec3b>(y1, x0);
  const auto& d = img.at<cv::Vec3b>(y1, x1);
  Eigen::Vector3d out;
  for (int k = 0; k < 3; ++k)
    out(k) = (1 - fy) * ((1 - fx) * a[k] + fx * b[k]) + fy * ((1 - fx) * c[k] + fx * d[k]);
  return out;
}

// 3×3 mean of bilinear samples step px apart: exact for a linear colour field.
Eigen::Vector3d neighbourhood_mean(const cv::Mat& img, double x, double y, double step) {
  if (step <= 0) return sample(img, x, y);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) sum += sample(img, x + dx * step, y + dy * step);
  return sum / 9.0;
}

double loop_area(const std::vector<Eigen::Vector2d>& p) {
  double a = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    const auto& u = p[i];
    const auto& v = p[(i + 1) % p.size()];
    a += u.x() * v.y() - u.y() * v.x();
  }
  return 0.5 * std::abs(a);
}

void check_input(const BlendInput& in) {
  if (!in.topology) throw Error("blend", "no topology");
  const size_t k = static_cast<size_t>(in.xy.cols());
  if (in.source_label.size() != k)
    throw Error("blend", std::to_string(in.source_label.size()) + " source labels for " + std::to_string(k) + " vertices");
  if (!in.visible.empty() && in.visible.size() != k)
    throw Error("blend", std::to_string(in.visible.size()) + " visibility flags for " + std::to_string(k) + " vertices");
  if (in.target.empty() || in.target.type() != CV_8UC3) throw Error("blend", "target is not an 8-bit BGR image");
  if (in.aligned_source.size() != in.target.size() || in.aligned_source.type() != CV_8UC3)
    throw Error("blend", "aligned source is not an 8-bit BGR image of the target's size");
  for (const auto& t : in.topology->triangles)
    for (int32_t v : t)
      if (v < 0 || static_cast<size_t>(v) >= k)
        throw Error("blend", "triangle vertex " + std::to_string(v) + " out of range for " + std::to_string(k) + " vertices");
  for (const auto& loop : in.seam_loops)
    for (int32_t v : loop)
      if (v < 0 || static_cast<size_t>(v) >= k)
        throw Error("blend", "seam vertex " + std::to_string(v) + " out of range for " + std::to_string(k) + " vertices");
}

}  // namespace

std::vector<std::vector<int32_t>> source_region_loops(const Topology& topology,
                                                      const std::vector<uint8_t>& source_label) {
  auto src = [&](int32_t v) { return v >= 0 && static_cast<size_t>(v) < source_label.size() && source_label[static_cast<size_t>(v)]; };
  std::unordered_set<uint64_t> directed;
  for (const auto& t : topology.triangles)
    if (src(t[0]) && src(t[1]) && src(t[2]))
      for (int e = 0; e < 3; ++e) directed.insert(edge_key(t[e], t[(e + 1) % 3]));
  // A boundary edge is a directed edge whose reverse no region triangle has.
  std::unordered_map<int32_t, std::vector<int32_t>> next;
  for (uint64_t key : directed) {
    const auto u = static_cast<int32_t>(key >> 32), v = static_cast<int32_t>(key & 0xffffffffu);
    if (!directed.count(edge_key(v, u))) next[u].push_back(v);
  }
  for (auto& [u, vs] : next) std::sort(vs.begin(), vs.end());  // deterministic walks
  std::vector<std::vector<int32_t>> loops;
  std::vector<int32_t> starts;
  for (const auto& [u, vs] : next) starts.push_back(u);
  std::sort(starts.begin(), starts.end());
  for (int32_t start : starts) {
    while (!next[start].empty()) {
      std::vector<int32_t> loop;
      int32_t u = start;
      do {  // every vertex has as many boundary edges in as out: the walk closes
        loop.push_back(u);
        auto& out = next[u];
        const int32_t v = out.back();
        out.pop_back();
        u = v;
      } while (u != start && !next[u].empty());
      loops.push_back(std::move(loop));
    }
  }
  std::stable_sort(loops.begin(), loops.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
  return loops;
}

BlendOutput blend_frame(const BlendInput& in, const BlendOptions& options) {
  check_input(in);
  const Topology& topo = *in.topology;
  const size_t k = static_cast<size_t>(in.xy.cols());
  auto visible = [&](int32_t v) { return in.visible.empty() || in.visible[static_cast<size_t>(v)]; };
  auto pos = [&](int32_t v) { return Eigen::Vector2d(in.xy(0, v), in.xy(1, v)); };

  BlendOutput out;
  out.image = in.target.clone();
  out.membrane = cv::Mat::zeros(in.target.size(), CV_32FC3);
  out.region = cv::Mat::zeros(in.target.size(), CV_8U);

  // The seam polygon ∂P(t) through its visible vertices, with d_k = I_T − I_S there.
  const bool derived = in.seam_loops.empty();
  std::vector<uint8_t> drawn = in.source_label;  // source-labelled and visible
  for (size_t v = 0; v < k; ++v) drawn[v] = drawn[v] && visible(static_cast<int32_t>(v));
  const auto loops = derived ? source_region_loops(topo, drawn) : in.seam_loops;
  std::vector<std::vector<Eigen::Vector2d>> polygon;
  std::vector<std::vector<int32_t>> polygon_ids;
  for (const auto& loop : loops) {
    std::vector<Eigen::Vector2d> p;
    std::vector<int32_t> ids;
    for (int32_t v : loop)
      if (visible(v)) p.push_back(pos(v)), ids.push_back(v);
    if (p.size() >= 3 && loop_area(p) > 0) polygon.push_back(std::move(p)), polygon_ids.push_back(std::move(ids));
  }
  if (derived && polygon.size() > 1) {  // outer first: the largest projected area
    size_t best = 0;
    for (size_t l = 1; l < polygon.size(); ++l)
      if (loop_area(polygon[l]) > loop_area(polygon[best])) best = l;
    std::swap(polygon[0], polygon[best]);
    std::swap(polygon_ids[0], polygon_ids[best]);
  }

  std::vector<std::array<int32_t, 3>> tris;
  std::vector<uint8_t> in_region(k, 0);
  for (const auto& t : topo.triangles) {
    bool ok = true;
    for (int32_t v : t) ok = ok && drawn[static_cast<size_t>(v)];
    if (!ok) continue;
    tris.push_back(t);
    for (int32_t v : t) in_region[static_cast<size_t>(v)] = 1;
  }
  if (polygon.empty() || tris.empty()) return out;

  std::vector<Eigen::Vector3d> d;
  for (const auto& ids : polygon_ids)
    for (int32_t v : ids) {
      const Eigen::Vector2d p = pos(v);
      d.push_back(neighbourhood_mean(in.target, p.x(), p.y(), options.sample_step) -
                  neighbourhood_mean(in.aligned_source, p.x(), p.y(), options.sample_step));
    }
  out.seam_vertices = static_cast<int>(d.size());

  // r(v) = Σ λ_k(v) d_k at the region's vertices.
  std::vector<cv::Vec3f> r(k, cv::Vec3f(0, 0, 0));
  for (size_t v = 0; v < k; ++v) {
    if (!in_region[v]) continue;
    const Eigen::VectorXd lambda = mean_value_coordinates(pos(static_cast<int32_t>(v)), polygon);
    Eigen::Vector3d rv = Eigen::Vector3d::Zero();
    for (Eigen::Index i = 0; i < lambda.size(); ++i) rv += lambda(i) * d[static_cast<size_t>(i)];
    r[v] = cv::Vec3f(static_cast<float>(rv(0)), static_cast<float>(rv(1)), static_cast<float>(rv(2)));
    ++out.region_vertices;
  }

  // Rasterise r barycentrically; pixel centres at integer coordinates.
  const int w = in.target.cols, h = in.target.rows;
  cv::Rect box;
  for (const auto& t : tris) {
    const Eigen::Vector2d a = pos(t[0]), b = pos(t[1]), c = pos(t[2]);
    const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (std::abs(area) < 1e-12) continue;
    const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), c.x()}))));
    const int x1 = std::min(w - 1, static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}))));
    const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({a.y(), b.y(), c.y()}))));
    const int y1 = std::min(h - 1, static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}))));
    if (x0 > x1 || y0 > y1) continue;
    box |= cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
    const cv::Vec3f ra = r[static_cast<size_t>(t[0])], rb = r[static_cast<size_t>(t[1])], rc = r[static_cast<size_t>(t[2])];
    // Barycentric λ_i(x, y) = α_i(y) + β_i x; per row, the span where all three
    // are ≥ kEdge, so the inner loop only writes.
    const double beta[3] = {(b.y() - c.y()) / area, (c.y() - a.y()) / area, (a.y() - b.y()) / area};
    constexpr double kEdge = -1e-7;  // shared edges are covered by both triangles (same values there)
    for (int y = y0; y <= y1; ++y) {
      const double alpha[3] = {(b.x() * (c.y() - y) - (b.y() - y) * c.x()) / area,
                               (c.x() * (a.y() - y) - (c.y() - y) * a.x()) / area,
                               (a.x() * (b.y() - y) - (a.y() - y) * b.x()) / area};
      double lo = x0, hi = x1;
      for (int i = 0; i < 3; ++i) {
        if (beta[i] > 0) lo = std::max(lo, (kEdge - alpha[i]) / beta[i]);
        else if (beta[i] < 0) hi = std::min(hi, (kEdge - alpha[i]) / beta[i]);
        else if (alpha[i] < kEdge) hi = lo - 1;
      }
      const int xs = static_cast<int>(std::ceil(lo)), xe = static_cast<int>(std::floor(hi));
      auto* m = out.membrane.ptr<cv::Vec3f>(y);
      auto* g = out.region.ptr<uint8_t>(y);
      for (int x = xs; x <= xe; ++x) {
        const float l0 = static_cast<float>(alpha[0] + beta[0] * x), l1 = static_cast<float>(alpha[1] + beta[1] * x);
        const float l2 = static_cast<float>(alpha[2] + beta[2] * x);
        m[x] = l0 * ra + l1 * rb + l2 * rc;
        g[x] = 255;
      }
    }
  }
  if (box.empty()) return out;

  // Inward feather: α = min(1, dist / (feather + 1)), dist = 1 + the number of
  // 3×3 erosions a pixel survives (chessboard distance to the outside; for a
  // 1–3 px ramp the metric hardly shows, and erosion costs a tenth of a
  // distance transform).
  const int rings = static_cast<int>(std::ceil(std::max(0.0f, options.feather_px)));
  const cv::Rect roi = cv::Rect(box.x - 1, box.y - 1, box.width + 2, box.height + 2) & cv::Rect(0, 0, w, h);
  cv::Mat dist;
  if (rings > 0) {
    cv::Mat inside = out.region(roi) / 255, eroded = out.region(roi).clone();
    dist = inside.clone();
    for (int i = 0; i < rings; ++i) {
      // Outside the frame counts as inside: the frame edge is no seam.
      cv::erode(eroded, eroded, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
      dist += eroded / 255;
    }
  }
  const float ramp = options.feather_px + 1;
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    const auto* g = out.region.ptr<uint8_t>(y);
    const auto* m = out.membrane.ptr<cv::Vec3f>(y);
    const auto* s = in.aligned_source.ptr<cv::Vec3b>(y);
    auto* o = out.image.ptr<cv::Vec3b>(y);
    const uint8_t* dr = rings > 0 ? dist.ptr<uint8_t>(y - roi.y) : nullptr;
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      if (!g[x]) continue;
      const float alpha = dr ? std::min(1.0f, static_cast<float>(dr[x - roi.x]) / ramp) : 1.0f;
      for (int c = 0; c < 3; ++c) {
        const float blended = static_cast<float>(s[x][c]) + m[x][c];
        o[x][c] = cv::saturate_cast<uint8_t>(o[x][c] + alpha * (blended - o[x][c]));
      }
    }
  }
  return out;
}

}  // namespace facebooth
