// Colour and lighting transfer on the mesh (colour.h): robust samples, a
// smooth gain field fitted on the skin, smoothed in time, applied per pixel.
#include <algorithm>
#include <cmath>
#include <set>

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <opencv2/imgproc.hpp>

#include "pipeline/align/align.h"
#include "pipeline/colour/colour.h"
#include "pipeline/common/error.h"

namespace facebooth {

ColourMode parse_colour_mode(const std::string& s) {
  if (s == "auto") return ColourMode::Auto;
  if (s == "off") return ColourMode::Off;
  throw Error("colour \"" + s + "\"", "unknown mode (auto | off)");
}

const char* to_string(ColourMode m) { return m == ColourMode::Auto ? "auto" : "off"; }

int sample_radius(double iod_px) {
  if (!std::isfinite(iod_px)) return 1;
  return std::clamp(static_cast<int>(std::lround(0.025 * iod_px)), 1, 6);
}

VertexColours robust_vertex_colours(const cv::Mat& bgr, const cv::Mat& coverage, const Eigen::Matrix2Xf& xy,
                                    const std::vector<uint8_t>& want, int radius) {
  if (bgr.empty() || bgr.type() != CV_8UC3) throw Error("colour", "image is not 8-bit BGR");
  if (!coverage.empty() && (coverage.size() != bgr.size() || coverage.type() != CV_8U))
    throw Error("colour", "coverage is not CV_8U of the image's size");
  const size_t k = static_cast<size_t>(xy.cols());
  if (!want.empty() && want.size() != k) throw Error("colour", "want flags do not match the vertex count");
  radius = std::max(0, radius);
  const int side = 2 * radius + 1, need = (side * side + 1) / 2;
  VertexColours out;
  out.colour.assign(k, cv::Vec3f(0, 0, 0));
  out.valid.assign(k, 0);
  std::vector<uint8_t> ch[3];
  for (auto& c : ch) c.reserve(static_cast<size_t>(side * side));
  for (size_t v = 0; v < k; ++v) {
    if (!want.empty() && !want[v]) continue;
    const float fx = xy(0, static_cast<Eigen::Index>(v)), fy = xy(1, static_cast<Eigen::Index>(v));
    if (!std::isfinite(fx) || !std::isfinite(fy)) continue;
    const int cx = static_cast<int>(std::lround(fx)), cy = static_cast<int>(std::lround(fy));
    for (auto& c : ch) c.clear();
    for (int y = std::max(0, cy - radius); y <= std::min(bgr.rows - 1, cy + radius); ++y) {
      const auto* p = bgr.ptr<cv::Vec3b>(y);
      const uint8_t* m = coverage.empty() ? nullptr : coverage.ptr<uint8_t>(y);
      for (int x = std::max(0, cx - radius); x <= std::min(bgr.cols - 1, cx + radius); ++x) {
        if (m && !m[x]) continue;
        for (int c = 0; c < 3; ++c) ch[c].push_back(p[x][c]);
      }
    }
    if (static_cast<int>(ch[0].size()) < need) continue;
    for (int c = 0; c < 3; ++c) {
      auto mid = ch[c].begin() + static_cast<long>(ch[c].size() / 2);
      std::nth_element(ch[c].begin(), mid, ch[c].end());
      out.colour[v][c] = *mid;
    }
    out.valid[v] = 1;
  }
  return out;
}

std::vector<uint8_t> skin_vertices(const FaceModel& model) {
  const Topology& topo = model.topology();
  const Eigen::VectorXf f = model.face(model.mean());
  auto at = [&](int32_t v) { return cv::Point2f(f(3 * v), f(3 * v + 1)); };
  auto lm = [&](int l) { return at(topo.landmarks[static_cast<size_t>(l)]); };
  auto hull_scaled = [&](int a, int b, float scale) {
    std::vector<cv::Point2f> pts, hull;
    cv::Point2f c(0, 0);
    for (int l = a; l <= b; ++l) c += lm(l);
    c *= 1.0f / static_cast<float>(b - a + 1);
    for (int l = a; l <= b; ++l) pts.push_back(c + (lm(l) - c) * scale);
    cv::convexHull(pts, hull);
    return hull;
  };
  std::vector<std::vector<cv::Point2f>> features;
  const float eye_w = static_cast<float>(cv::norm(lm(39) - lm(36)));
  for (int side = 0; side < 2; ++side) {
    features.push_back(hull_scaled(36 + 6 * side, 41 + 6 * side, 1.5f));
    std::vector<cv::Point2f> brow, hull;  // the brow line, thickened up and down
    for (int l = 17 + 5 * side; l <= 21 + 5 * side; ++l) {
      brow.push_back(lm(l) + cv::Point2f(0, 0.25f * eye_w));
      brow.push_back(lm(l) - cv::Point2f(0, 0.25f * eye_w));
    }
    cv::convexHull(brow, hull);
    features.push_back(hull);
  }
  features.push_back(hull_scaled(48, 59, 1.2f));  // lips and mouth interior
  features.push_back(hull_scaled(31, 35, 1.3f));  // nostrils
  std::vector<uint8_t> skin(static_cast<size_t>(model.vertex_count()), 1);
  for (int32_t v = 0; v < model.vertex_count(); ++v)
    for (const auto& poly : features)
      if (cv::pointPolygonTest(poly, at(v), false) >= 0) skin[static_cast<size_t>(v)] = 0;
  for (int32_t v : topo.hole_centres) skin[static_cast<size_t>(v)] = 0;
  for (int32_t v : topo.boundary_loop) skin[static_cast<size_t>(v)] = 0;  // hair and background reach it
  return skin;
}

GainField gain_field(const Topology& topo, const VertexColours& source, const VertexColours& target,
                     const std::vector<uint8_t>& skin, const ColourOptions& o) {
  const size_t k = source.colour.size();
  if (target.colour.size() != k || skin.size() != k || source.valid.size() != k || target.valid.size() != k)
    throw Error("colour", "source, target and skin sizes differ");
  GainField out;
  out.gain.assign(k, cv::Vec3f(1, 1, 1));
  std::vector<int> data;
  Eigen::MatrixXd rho = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(k), 3);
  for (size_t v = 0; v < k; ++v) {
    if (!skin[v] || !source.valid[v] || !target.valid[v]) continue;
    data.push_back(static_cast<int>(v));
    for (int c = 0; c < 3; ++c)
      rho(static_cast<Eigen::Index>(v), c) = std::log((target.colour[v][c] + 4.0) / (source.colour[v][c] + 4.0));
  }
  if (static_cast<int>(data.size()) < o.min_skin_vertices) return out;

  std::set<std::pair<int, int>> edges;
  for (const auto& t : topo.triangles)
    for (int e = 0; e < 3; ++e) {
      const int a = t[static_cast<size_t>(e)], b = t[static_cast<size_t>((e + 1) % 3)];
      if (a < 0 || b < 0 || static_cast<size_t>(a) >= k || static_cast<size_t>(b) >= k)
        throw Error("colour", "triangle vertex out of range");
      edges.insert({std::min(a, b), std::max(a, b)});
    }
  // μ L + ε I is fixed; the data weights change with the reweighting.
  std::vector<Eigen::Triplet<double>> base;
  Eigen::VectorXd degree = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(k));
  for (const auto& [a, b] : edges) {
    base.emplace_back(a, b, -o.smoothness);
    base.emplace_back(b, a, -o.smoothness);
    degree(a) += o.smoothness;
    degree(b) += o.smoothness;
  }
  constexpr double kRidge = 1e-3, kHuber = 0.08;  // Huber knee in log units (≈ 8 %)
  constexpr double kMaxShading = 1.6;               // the local (shading) part of the gain, at most ×/÷ this
  std::vector<double> w(data.size(), 1.0);
  Eigen::MatrixXd l = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(k), 3);
  for (int pass = 0; pass < 3; ++pass) {
    std::vector<Eigen::Triplet<double>> trip = base;
    Eigen::VectorXd diag = degree.array() + kRidge;
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(k), 3);
    for (size_t i = 0; i < data.size(); ++i) {
      diag(data[i]) += w[i];
      rhs.row(data[i]) = w[i] * rho.row(data[i]);
    }
    for (Eigen::Index v = 0; v < diag.size(); ++v) trip.emplace_back(v, v, diag(v));
    Eigen::SparseMatrix<double> A(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(k));
    A.setFromTriplets(trip.begin(), trip.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
    if (solver.info() != Eigen::Success) return out;
    l = solver.solve(rhs);
    for (size_t i = 0; i < data.size(); ++i) {
      const double r = (l.row(data[i]) - rho.row(data[i])).norm() / std::sqrt(3.0);
      w[i] = r <= kHuber ? 1.0 : kHuber / r;
    }
  }
  // Tone per channel, shading achromatic and bounded: g = exp(l0 + s_v) with
  // l0 the median log-ratio over the skin (weighted by the final Huber
  // weights) and s_v the channel mean of the field's deviation from it, within
  // ±log 1.6 — so no vertex gets a hue of its own (a tinted eye socket or a
  // beard lit pink) and shading cannot brighten a dark region without bound.
  Eigen::Vector3d l0;
  for (int c = 0; c < 3; ++c) {
    std::vector<double> vals;
    for (size_t i = 0; i < data.size(); ++i) vals.push_back(rho(data[i], c));
    std::nth_element(vals.begin(), vals.begin() + static_cast<long>(vals.size() / 2), vals.end());
    l0(c) = std::clamp(vals[vals.size() / 2], std::log(0.25), std::log(4.0));
  }
  const double bound = std::log(kMaxShading);
  for (size_t v = 0; v < k; ++v) {
    const double sv = std::clamp((l.row(static_cast<Eigen::Index>(v)).transpose() - l0).mean(), -bound, bound);
    for (int c = 0; c < 3; ++c) out.gain[v][c] = static_cast<float>(std::exp(l0(c) + sv));
  }
  out.valid = true;
  return out;
}

void smooth_gains_in_time(std::vector<GainField>& fields, double sigma) {
  if (fields.empty() || !(sigma > 0)) return;
  const size_t n = fields.size();
  size_t k = 0;
  for (const auto& f : fields)
    if (f.valid) k = f.gain.size();
  if (k == 0) return;
  const int reach = static_cast<int>(std::ceil(3 * sigma));
  std::vector<double> kernel(static_cast<size_t>(reach + 1));
  for (int i = 0; i <= reach; ++i) kernel[static_cast<size_t>(i)] = std::exp(-0.5 * i * i / (sigma * sigma));
  std::vector<GainField> out(n);
  for (size_t t = 0; t < n; ++t) {
    std::vector<Eigen::Vector3d> sum(k, Eigen::Vector3d::Zero());
    double wsum = 0;
    for (int d = -reach; d <= reach; ++d) {
      const long u = static_cast<long>(t) + d;
      if (u < 0 || u >= static_cast<long>(n) || !fields[static_cast<size_t>(u)].valid) continue;
      const double w = kernel[static_cast<size_t>(std::abs(d))];
      const auto& g = fields[static_cast<size_t>(u)].gain;
      for (size_t v = 0; v < k; ++v)
        for (int c = 0; c < 3; ++c) sum[v](c) += w * std::log(static_cast<double>(g[v][c]));
      wsum += w;
    }
    out[t].gain.assign(k, cv::Vec3f(1, 1, 1));
    if (wsum <= 0) continue;  // no valid frame near: gains of 1
    out[t].valid = true;
    for (size_t v = 0; v < k; ++v)
      for (int c = 0; c < 3; ++c) out[t].gain[v][c] = static_cast<float>(std::exp(sum[v](c) / wsum));
  }
  fields = std::move(out);
}

namespace {

// g ⊙ s with the hue kept: if a channel would pass 255, all three gains shrink alike.
inline cv::Vec3f gained(const cv::Vec3f& s, cv::Vec3f g) {
  const float top = std::max({s[0] * g[0], s[1] * g[1], s[2] * g[2]});
  if (top > 255.0f) g *= 255.0f / top;
  return cv::Vec3f(s[0] * g[0], s[1] * g[1], s[2] * g[2]);
}

}  // namespace

std::vector<cv::Vec3f> apply_gain(const std::vector<cv::Vec3f>& colours, const std::vector<cv::Vec3f>& gain) {
  if (colours.size() != gain.size()) throw Error("colour", "colours and gains differ in count");
  std::vector<cv::Vec3f> out(colours.size());
  for (size_t v = 0; v < colours.size(); ++v) out[v] = gained(colours[v], gain[v]);
  return out;
}

cv::Mat apply_gain(const cv::Mat& aligned, const cv::Mat& coverage, const Topology& topo, const Eigen::Matrix2Xf& xy,
                   const std::vector<cv::Vec3f>& gain) {
  if (aligned.empty() || aligned.type() != CV_8UC3) throw Error("colour", "aligned source is not 8-bit BGR");
  if (coverage.size() != aligned.size() || coverage.type() != CV_8U)
    throw Error("colour", "coverage is not CV_8U of the aligned source's size");
  const MeshField field = interpolate_on_mesh(topo.triangles, xy, gain, aligned.size());
  cv::Mat out = aligned.clone();
  if (field.box.empty()) return out;
  for (int y = field.box.y; y < field.box.y + field.box.height; ++y) {
    const auto* g = field.values.ptr<cv::Vec3f>(y);
    const uint8_t* d = field.drawn.ptr<uint8_t>(y);
    const uint8_t* c = coverage.ptr<uint8_t>(y);
    auto* p = out.ptr<cv::Vec3b>(y);
    for (int x = field.box.x; x < field.box.x + field.box.width; ++x) {
      if (!c[x] || !d[x]) continue;
      const cv::Vec3f s(p[x][0], p[x][1], p[x][2]);
      const cv::Vec3f r = gained(s, g[x]);
      for (int ch = 0; ch < 3; ++ch) p[x][ch] = cv::saturate_cast<uint8_t>(r[ch]);
    }
  }
  return out;
}

cv::Mat draw_gain(const cv::Mat& target, const Topology& topo, const Eigen::Matrix2Xf& xy,
                  const std::vector<cv::Vec3f>& gain, const std::vector<uint8_t>& skin) {
  if (target.empty() || target.type() != CV_8UC3) throw Error("colour", "target is not 8-bit BGR");
  cv::Mat out = target * 0.4;
  const MeshField field = interpolate_on_mesh(topo.triangles, xy, gain, target.size());
  for (int y = field.box.y; y < field.box.y + field.box.height; ++y) {
    const auto* g = field.values.ptr<cv::Vec3f>(y);
    const uint8_t* d = field.drawn.ptr<uint8_t>(y);
    auto* p = out.ptr<cv::Vec3b>(y);
    for (int x = field.box.x; x < field.box.x + field.box.width; ++x)
      if (d[x])
        for (int c = 0; c < 3; ++c) p[x][c] = cv::saturate_cast<uint8_t>(128.0f + 256.0f * std::log2(g[x][c]));
  }
  for (size_t v = 0; v < skin.size() && v < static_cast<size_t>(xy.cols()); ++v)
    if (skin[v])
      cv::circle(out, cv::Point2f(xy(0, static_cast<Eigen::Index>(v)), xy(1, static_cast<Eigen::Index>(v))), 1,
                 cv::Scalar(255, 255, 255), cv::FILLED);
  return out;
}

}  // namespace facebooth
