// Mesh-centric membrane blending (§6 "Compositing", Farbman et al. 2009): the
// membrane is evaluated with MVC at the region's mesh vertices only, then
// rasterised across the triangles, so the cost is O(region vertices × seam
// vertices + region pixels), not O(pixels × seam vertices).
#include <array>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <unordered_map>
#include <unordered_set>

#include <opencv2/imgproc.hpp>

#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"

namespace facebooth {
namespace {

constexpr double kOutlier = 10;  // 8-bit levels: below this a seam difference is never an outlier

// The ratio membrane's seam difference L·ln((T + ε)/(S + ε)) of one channel.
double log_ratio(double t, double s) { return kRatioUnits * std::log((t + kRatioEpsilon) / (s + kRatioEpsilon)); }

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

void check_input(const BlendInput& in, bool need_images = true) {
  if (!in.topology) throw Error("blend", "no topology");
  const size_t k = static_cast<size_t>(in.xy.cols());
  if (in.source_label.size() != k)
    throw Error("blend", std::to_string(in.source_label.size()) + " source labels for " + std::to_string(k) + " vertices");
  if (!in.visible.empty() && in.visible.size() != k)
    throw Error("blend", std::to_string(in.visible.size()) + " visibility flags for " + std::to_string(k) + " vertices");
  if (need_images && (in.target.empty() || in.target.type() != CV_8UC3))
    throw Error("blend", "target is not an 8-bit BGR image");
  if (need_images && (in.aligned_source.size() != in.target.size() || in.aligned_source.type() != CV_8UC3))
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

// The triangles whose three vertices are flagged.
std::vector<std::array<int32_t, 3>> region_triangles(const Topology& topo, const std::vector<uint8_t>& flags) {
  std::vector<std::array<int32_t, 3>> tris;
  for (const auto& t : topo.triangles)
    if (flags[static_cast<size_t>(t[0])] && flags[static_cast<size_t>(t[1])] && flags[static_cast<size_t>(t[2])])
      tris.push_back(t);
  return tris;
}

// Distance from p to the nearest edge of the polygon's loops.
double distance_to_loops(const Eigen::Vector2d& p, const std::vector<std::vector<Eigen::Vector2d>>& polygon) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& loop : polygon)
    for (size_t i = 0; i < loop.size(); ++i) {
      const Eigen::Vector2d a = loop[i], b = loop[(i + 1) % loop.size()], ab = b - a;
      const double len2 = ab.squaredNorm();
      const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
      best = std::min(best, (p - (a + t * ab)).norm());
    }
  return best;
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

MembraneKind parse_membrane_kind(const std::string& s) {
  if (s == "ratio") return MembraneKind::Ratio;
  if (s == "additive") return MembraneKind::Additive;
  throw Error("membrane \"" + s + "\"", "unknown kind (ratio | additive)");
}

const char* to_string(MembraneKind k) { return k == MembraneKind::Ratio ? "ratio" : "additive"; }

std::vector<cv::Vec3f> seam_differences(const std::vector<cv::Vec3f>& target, const std::vector<cv::Vec3f>& source,
                                        MembraneKind kind) {
  if (target.size() != source.size())
    throw Error("blend", std::to_string(target.size()) + " target colours for " + std::to_string(source.size()) +
                             " source colours");
  std::vector<cv::Vec3f> d(target.size());
  for (size_t v = 0; v < d.size(); ++v)
    for (int c = 0; c < 3; ++c)
      d[v][c] = kind == MembraneKind::Additive
                    ? target[v][c] - source[v][c]
                    : static_cast<float>(log_ratio(std::max(0.0f, target[v][c]), std::max(0.0f, source[v][c])));
  return d;
}

VertexMembrane vertex_membrane(const BlendInput& in, const BlendOptions& options) {
  check_input(in, in.seam_difference.empty());
  const Topology& topo = *in.topology;
  const size_t k = static_cast<size_t>(in.xy.cols());
  auto visible = [&](int32_t v) { return in.visible.empty() || in.visible[static_cast<size_t>(v)]; };
  auto pos = [&](int32_t v) { return Eigen::Vector2d(in.xy(0, v), in.xy(1, v)); };

  VertexMembrane out;
  out.r.assign(k, cv::Vec3f(0, 0, 0));
  out.in_region.assign(k, 0);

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

  std::vector<uint8_t> in_region(k, 0);
  for (const auto& t : region_triangles(topo, drawn))
    for (int32_t v : t) in_region[static_cast<size_t>(v)] = 1;
  if (polygon.empty()) return out;

  if (!in.seam_difference.empty() && in.seam_difference.size() != k)
    throw Error("blend", std::to_string(in.seam_difference.size()) + " seam differences for " + std::to_string(k) +
                             " vertices");
  std::vector<Eigen::Vector3d> d;
  for (const auto& ids : polygon_ids) {
    std::vector<Eigen::Vector3d> loop_d;
    for (int32_t v : ids) {
      if (!in.seam_difference.empty()) {
        const cv::Vec3f& sd = in.seam_difference[static_cast<size_t>(v)];
        loop_d.emplace_back(sd[0], sd[1], sd[2]);
        continue;
      }
      const Eigen::Vector2d p = pos(v);
      const Eigen::Vector3d t = neighbourhood_mean(in.target, p.x(), p.y(), options.sample_step);
      const Eigen::Vector3d s = neighbourhood_mean(in.aligned_source, p.x(), p.y(), options.sample_step);
      if (options.membrane == MembraneKind::Additive) {
        loop_d.push_back(t - s);
      } else {
        Eigen::Vector3d q;
        for (int c = 0; c < 3; ++c) q(c) = log_ratio(t(c), s(c));
        loop_d.push_back(q);
      }
    }
    if (!in.seam_trusted.empty()) {
      if (in.seam_trusted.size() != k)
        throw Error("blend", std::to_string(in.seam_trusted.size()) + " trust flags for " + std::to_string(k) +
                                 " vertices");
      std::vector<size_t> good;
      for (size_t i = 0; i < ids.size(); ++i)
        if (in.seam_trusted[static_cast<size_t>(ids[i])]) good.push_back(i);
      if (!good.empty() && good.size() < ids.size()) {
        const size_t n = ids.size();
        std::vector<Eigen::Vector3d> filled = loop_d;
        for (size_t g = 0; g < good.size(); ++g) {  // the untrusted run after good[g], up to the next trusted one
          const size_t a = good[g], b = good[(g + 1) % good.size()];
          const size_t gap = (b + n - a) % n == 0 ? n : (b + n - a) % n;
          for (size_t j = 1; j < gap; ++j) {
            const double t = static_cast<double>(j) / static_cast<double>(gap);
            filled[(a + j) % n] = (1 - t) * loop_d[a] + t * loop_d[b];
          }
        }
        loop_d = std::move(filled);
      }
    }
    // Robust along the loop (a Hampel filter): per channel, a value further
    // than max(kOutlier, 3 MAD·1.48) from the median of the window around it
    // is an outlier and takes the median; the others stay, so smooth (e.g.
    // linear) differences pass exactly.
    const int reach = std::min(options.seam_median, static_cast<int>(loop_d.size() - 1) / 2);
    const long n = static_cast<long>(loop_d.size());
    std::vector<double> win, dev;
    for (size_t i = 0; i < loop_d.size(); ++i) {
      Eigen::Vector3d m = loop_d[i];
      for (int c = 0; reach > 0 && c < 3; ++c) {
        win.clear();
        for (int j = -reach; j <= reach; ++j)
          win.push_back(loop_d[static_cast<size_t>(((static_cast<long>(i) + j) % n + n) % n)](c));
        dev = win;
        std::nth_element(win.begin(), win.begin() + reach, win.end());
        const double med = win[static_cast<size_t>(reach)];
        for (double& x : dev) x = std::abs(x - med);
        std::nth_element(dev.begin(), dev.begin() + reach, dev.end());
        if (std::abs(m(c) - med) > std::max(kOutlier, 3 * 1.4826 * dev[static_cast<size_t>(reach)])) m(c) = med;
      }
      d.push_back(m);
    }
  }
  // Bounded by what the seam as a whole explains: per channel, within
  // max(kOutlier, 3 robust σ) of the median over all seam vertices. A run of
  // vertices on an occluder (the target's hair across the forehead) is
  // longer than the window above; clamped here, it cannot tint the face.
  if (options.seam_median > 0 && d.size() >= 3) {
    for (int c = 0; c < 3; ++c) {
      std::vector<double> all, dev;
      for (const auto& x : d) all.push_back(x(c));
      const size_t mid = all.size() / 2;
      std::nth_element(all.begin(), all.begin() + static_cast<long>(mid), all.end());
      const double med = all[mid];
      for (const auto& x : d) dev.push_back(std::abs(x(c) - med));
      std::nth_element(dev.begin(), dev.begin() + static_cast<long>(mid), dev.end());
      const double bound = std::max(kOutlier, 3 * 1.4826 * dev[mid]);
      for (auto& x : d) x(c) = std::clamp(x(c), med - bound, med + bound);
    }
  }
  out.seam_vertices = static_cast<int>(d.size());
  Eigen::Vector3d d_lo = d.front(), d_hi = d.front();
  for (const auto& x : d) d_lo = d_lo.cwiseMin(x), d_hi = d_hi.cwiseMax(x);

  // r(v) = Σ λ_k(v) d_k at the region's vertices, within the seam's range;
  // the chroma part of d_k (what differs from its luma-weighted mean) fades
  // with the distance from the seam (BlendOptions::seam_chroma_reach).
  const double reach = options.seam_chroma_reach * std::sqrt(loop_area(polygon[0]));
  const Eigen::Vector3d luma(0.114, 0.587, 0.299);  // B, G, R
  std::vector<cv::Vec3f>& r = out.r;
  for (size_t v = 0; v < k; ++v) {
    if (!in_region[v]) continue;
    const Eigen::Vector2d p = pos(static_cast<int32_t>(v));
    const Eigen::VectorXd lambda = mean_value_coordinates(p, polygon);
    Eigen::Vector3d rv = Eigen::Vector3d::Zero();
    for (Eigen::Index i = 0; i < lambda.size(); ++i) rv += lambda(i) * d[static_cast<size_t>(i)];
    rv = rv.cwiseMax(d_lo).cwiseMin(d_hi);
    if (reach > 0) {  // (after the range: a grey shift may lie outside a channel's)
      const double x = distance_to_loops(p, polygon) / reach;
      const double grey = luma.dot(rv);
      rv = Eigen::Vector3d::Constant(grey) + std::exp(-x * x) * (rv - Eigen::Vector3d::Constant(grey));
    }
    r[v] = cv::Vec3f(static_cast<float>(rv(0)), static_cast<float>(rv(1)), static_cast<float>(rv(2)));
    out.in_region[v] = 1;
    ++out.region_vertices;
  }
  return out;
}


cv::Mat feather_steps(const cv::Mat& region, const cv::Rect& roi, float feather_px) {
  if (region.type() != CV_8U) throw Error("blend", "feather region is not CV_8U");
  const cv::Rect frame(0, 0, region.cols, region.rows);
  if ((roi & frame) != roi) throw Error("blend", "feather rectangle leaves the frame");
  // A 1–3 px ramp hardly shows the chessboard metric, and erosion costs a
  // tenth of a distance transform. Eroded over `roi` grown by the rings: a
  // pixel of `roi` is then never within reach of the grown box's own border,
  // and at the frame's edge both replicate.
  const int rings = static_cast<int>(std::ceil(std::max(0.0f, feather_px)));
  const cv::Rect grown = cv::Rect(roi.x - rings, roi.y - rings, roi.width + 2 * rings, roi.height + 2 * rings) & frame;
  cv::Mat steps = region(grown) / 255, eroded = region(grown).clone();
  for (int i = 0; i < rings; ++i) {
    cv::erode(eroded, eroded, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
    steps += eroded / 255;
  }
  return steps(cv::Rect(roi.tl() - grown.tl(), roi.size()));
}

BlendOutput blend_frame(const BlendInput& in, const BlendOptions& options) {
  check_input(in);
  const Topology& topo = *in.topology;
  const size_t k = static_cast<size_t>(in.xy.cols());
  BlendOutput out;
  out.image = in.target.clone();
  out.membrane = cv::Mat(0, 0, CV_32FC3);  // box-sized once the region is drawn
  out.region = cv::Mat::zeros(in.target.size(), CV_8U);
  std::vector<uint8_t> drawn = in.source_label;  // source-labelled and visible
  for (size_t v = 0; v < k; ++v) drawn[v] = drawn[v] && (in.visible.empty() || in.visible[v]);
  const std::vector<std::array<int32_t, 3>> tris = region_triangles(topo, drawn);
  std::vector<cv::Vec3f> r;
  if (in.vertex_membrane.empty()) {
    const VertexMembrane m = vertex_membrane(in, options);
    if (m.seam_vertices == 0) return out;
    out.seam_vertices = m.seam_vertices;
    out.region_vertices = m.region_vertices;
    r = m.r;
  } else {
    if (in.vertex_membrane.size() != k)
      throw Error("blend", std::to_string(in.vertex_membrane.size()) + " membrane values for " + std::to_string(k) +
                               " vertices");
    r = in.vertex_membrane;
  }
  if (tris.empty()) return out;

  // Rasterise r barycentrically; pixel centres at integer coordinates.
  const int w = in.target.cols, h = in.target.rows;
  MeshField field = interpolate_on_mesh(tris, in.xy, r, in.target.size());
  const cv::Rect box = field.box;
  out.membrane = field.values;
  out.box = box;
  if (box.empty()) return out;
  cv::Mat region_box = out.region(box);
  field.drawn.copyTo(region_box);
  if (!in.valid.empty()) {
    if (in.valid.size() != in.target.size() || in.valid.type() != CV_8U)
      throw Error("blend", "valid mask is not CV_8U of the target's size");
    region_box &= in.valid(box);
    out.membrane.setTo(cv::Scalar::all(0), region_box == 0);
  }

  // Inward feather (feather_steps()): α = min(1, steps / (feather + 1)).
  const cv::Rect roi = cv::Rect(box.x - 1, box.y - 1, box.width + 2, box.height + 2) & cv::Rect(0, 0, w, h);
  const cv::Mat steps = feather_steps(out.region, roi, options.feather_px);
  // The ratio membrane's floor per source level, L·ln(ε/(S + ε)): the same
  // floats as computing it per pixel, 256 logs instead of one a channel and pixel.
  std::array<float, 256> ratio_lo{};
  if (options.membrane != MembraneKind::Additive) {
    constexpr float eps = static_cast<float>(kRatioEpsilon), units = static_cast<float>(kRatioUnits);
    for (int v = 0; v < 256; ++v) ratio_lo[static_cast<size_t>(v)] = units * std::log(eps / (static_cast<float>(v) + eps));
  }
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    const auto* g = out.region.ptr<uint8_t>(y);
    // The region lies inside box: a row of roi outside it has no region pixel.
    if (y < box.y || y >= box.y + box.height) continue;
    const auto* m = out.membrane.ptr<cv::Vec3f>(y - box.y);  // index x − box.x
    const auto* s = in.aligned_source.ptr<cv::Vec3b>(y);
    auto* o = out.image.ptr<cv::Vec3b>(y);
    const uint8_t* dr = steps.ptr<uint8_t>(y - roi.y);
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      if (!g[x]) continue;
      const float alpha = feather_alpha(dr[x - roi.x], options.feather_px);
      // Below 0: r shortened alike in all channels (S's hue). Past 255: the
      // corrected pixel scaled down whole, keeping its own hue (blend.h).
      float scale = 1;
      cv::Vec3f blended;
      if (options.membrane == MembraneKind::Additive) {
        for (int c = 0; c < 3; ++c) {
          const float sc = s[x][c], mc = m[x - box.x][c];
          if (sc + mc < 0.0f && mc < 0) scale = std::min(scale, -sc / mc);
        }
        for (int c = 0; c < 3; ++c) blended[c] = static_cast<float>(s[x][c]) + scale * m[x - box.x][c];
      } else {
        // (S + ε)·exp(r/L) − ε ≥ 0 ⇔ r ≥ L·ln(ε/(S + ε)).
        constexpr float eps = static_cast<float>(kRatioEpsilon), units = static_cast<float>(kRatioUnits);
        for (int c = 0; c < 3; ++c) {
          const float mc = m[x - box.x][c], lo = ratio_lo[s[x][c]];
          if (mc < lo && mc < 0) scale = std::min(scale, lo / mc);
        }
        for (int c = 0; c < 3; ++c)
          blended[c] = (static_cast<float>(s[x][c]) + eps) * std::exp(scale * m[x - box.x][c] / units) - eps;
      }
      const float top = std::max({blended[0], blended[1], blended[2]});
      if (top > 255.0f) blended *= 255.0f / top;
      for (int c = 0; c < 3; ++c) o[x][c] = cv::saturate_cast<uint8_t>(o[x][c] + alpha * (blended[c] - o[x][c]));
    }
  }
  return out;
}

}  // namespace facebooth

namespace facebooth {

void smooth_membrane_in_time(std::vector<VertexMembrane>& frames, double sigma) {
  if (frames.empty() || !(sigma > 0)) return;
  const int reach = static_cast<int>(std::ceil(3 * sigma));
  const long n = static_cast<long>(frames.size());
  std::vector<double> weight(static_cast<size_t>(reach) + 1);  // by |u − t|: the same doubles as computing each
  for (long d = 0; d <= reach; ++d) weight[static_cast<size_t>(d)] = std::exp(-0.5 * static_cast<double>(d * d) / (sigma * sigma));
  std::vector<std::vector<cv::Vec3f>> smoothed(frames.size());
  for (long t = 0; t < n; ++t) {
    const VertexMembrane& f = frames[static_cast<size_t>(t)];
    smoothed[static_cast<size_t>(t)] = f.r;
    for (size_t v = 0; v < f.r.size(); ++v) {
      if (!f.in_region[v]) continue;
      cv::Vec3d sum(0, 0, 0);
      double wsum = 0;
      for (long u = std::max(0L, t - reach); u <= std::min(n - 1, t + reach); ++u) {
        const VertexMembrane& g = frames[static_cast<size_t>(u)];
        if (v >= g.in_region.size() || !g.in_region[v]) continue;
        const double w = weight[static_cast<size_t>(std::abs(u - t))];
        sum += w * cv::Vec3d(g.r[v]);
        wsum += w;
      }
      smoothed[static_cast<size_t>(t)][v] = cv::Vec3f(sum * (1.0 / wsum));
    }
  }
  for (size_t t = 0; t < frames.size(); ++t) frames[t].r = std::move(smoothed[t]);
}

std::vector<cv::Vec3f> smoothed_membrane_at(const std::vector<const VertexMembrane*>& window, size_t centre,
                                            double sigma) {
  const VertexMembrane& f = *window.at(centre);
  std::vector<cv::Vec3f> out = f.r;
  if (!(sigma > 0)) return out;
  const long reach = static_cast<long>(std::ceil(3 * sigma)), n = static_cast<long>(window.size());
  const long t = static_cast<long>(centre);
  for (size_t v = 0; v < f.r.size(); ++v) {
    if (!f.in_region[v]) continue;
    cv::Vec3d sum(0, 0, 0);
    double wsum = 0;
    for (long u = std::max(0L, t - reach); u <= std::min(n - 1, t + reach); ++u) {
      const VertexMembrane* g = window[static_cast<size_t>(u)];
      if (!g || v >= g->in_region.size() || !g->in_region[v]) continue;
      const double w = std::exp(-0.5 * static_cast<double>((u - t) * (u - t)) / (sigma * sigma));
      sum += w * cv::Vec3d(g->r[v]);
      wsum += w;
    }
    out[v] = cv::Vec3f(sum * (1.0 / wsum));
  }
  return out;
}

}  // namespace facebooth
