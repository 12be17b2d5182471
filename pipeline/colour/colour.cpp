// Colour and lighting transfer on the mesh (colour.h): robust samples, a
// smooth gain field fitted on the skin, smoothed in time, applied per pixel.
#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <memory>
#include <set>

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <opencv2/imgproc.hpp>

#include "pipeline/align/align.h"
#include "pipeline/colour/colour.h"
#include "pipeline/common/error.h"
#include "pipeline/common/lab_tables.h"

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

namespace {

inline double luma(const cv::Vec3f& bgr) { return 0.114 * bgr[0] + 0.587 * bgr[1] + 0.299 * bgr[2]; }

// BGR (0..255, float) <-> CIE Lab (L 0..100, a, b about 0), in place.
void to_lab(std::vector<cv::Vec3f>& c) {
  if (c.empty()) return;
  prepare_lab_tables();
  cv::Mat m(1, static_cast<int>(c.size()), CV_32FC3, c.data());
  m *= 1.0 / 255.0;
  cv::cvtColor(m, m, cv::COLOR_BGR2Lab);
}
void from_lab(std::vector<cv::Vec3f>& c) {
  if (c.empty()) return;
  prepare_lab_tables();
  cv::Mat m(1, static_cast<int>(c.size()), CV_32FC3, c.data());
  cv::cvtColor(m, m, cv::COLOR_Lab2BGR);
  m *= 255.0;
}

// (a, b) ↦ z·(a + ib): the chroma plane turned and scaled about neutral grey.
inline void turn_chroma(cv::Vec3f& lab, const cv::Vec2f& z) {
  const float a = lab[1], b = lab[2];
  lab[1] = z[0] * a - z[1] * b;
  lab[2] = z[1] * a + z[0] * b;
}

inline bool is_identity(const cv::Vec2f& z) { return z[0] == 1.0f && z[1] == 0.0f; }

// g·s, one gain for all three channels, the hue kept. A brightening gain
// (g > 1) rolls highlights off into 255 instead of clipping them flat: above
// the knee (224) the brightest channel x = g·max(s) ∈ [224, 255 g] maps by
// f(x) = 224 + 31 t (1 + c) / (t + c), t = (x − 224) / (255 g − 224),
// c = 31 / (255 (g − 1)) — f(224) = 224 with slope 1, f(255 g) = 255. g ≤ 1
// (and g = 1 exactly: a same-person replay) is the plain product.
inline cv::Vec3f gained(const cv::Vec3f& s, float g) {
  constexpr float kKnee = 224.0f, kRoom = 255.0f - kKnee;
  const float x = g * std::max({s[0], s[1], s[2]});
  if (g > 1.0f && x > kKnee) {
    const float top = 255.0f * g, c = kRoom / (top - 255.0f);
    const float t = std::min(1.0f, (x - kKnee) / (top - kKnee));
    g *= (kKnee + kRoom * t * (1 + c) / (t + c)) / x;
  }
  return s * g;
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

// The brightness fit's fixed part (colour.h): μ L + ε I over the mesh's
// edges, compressed once; each fit writes only its diagonal.
struct GainSolver::Impl {
  size_t k = 0;
  ColourOptions o;
  Eigen::SparseMatrix<double> a;             // the pattern; off-diagonals −μ, fixed
  std::vector<Eigen::Index> diag_at;         // a.valuePtr()[diag_at[v]] is entry (v, v)
  Eigen::VectorXd degree;                    // μ · (edges at v)
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;  // ordered (AMD) and analysed once
};

GainSolver::GainSolver(const Topology& topo, size_t k, const ColourOptions& o) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.k = k;
  m.o = o;
  std::set<std::pair<int, int>> edges;
  for (const auto& t : topo.triangles)
    for (int e = 0; e < 3; ++e) {
      const int a = t[static_cast<size_t>(e)], b = t[static_cast<size_t>((e + 1) % 3)];
      if (a < 0 || b < 0 || static_cast<size_t>(a) >= k || static_cast<size_t>(b) >= k)
        throw Error("colour", "triangle vertex out of range");
      edges.insert({std::min(a, b), std::max(a, b)});
    }
  std::vector<Eigen::Triplet<double>> trip;
  m.degree = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(k));
  for (const auto& [a, b] : edges) {
    trip.emplace_back(a, b, -o.smoothness);
    trip.emplace_back(b, a, -o.smoothness);
    m.degree(a) += o.smoothness;
    m.degree(b) += o.smoothness;
  }
  for (Eigen::Index v = 0; v < static_cast<Eigen::Index>(k); ++v) trip.emplace_back(v, v, 1.0);
  m.a.resize(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(k));
  m.a.setFromTriplets(trip.begin(), trip.end());
  m.diag_at.assign(k, -1);
  for (Eigen::Index c = 0; c < m.a.outerSize(); ++c)
    for (Eigen::Index p = m.a.outerIndexPtr()[c]; p < m.a.outerIndexPtr()[c + 1]; ++p)
      if (m.a.innerIndexPtr()[p] == c) m.diag_at[static_cast<size_t>(c)] = p;
  m.solver.analyzePattern(m.a);
}

GainSolver::~GainSolver() = default;
GainSolver::GainSolver(GainSolver&&) noexcept = default;
GainSolver& GainSolver::operator=(GainSolver&&) noexcept = default;

GainField gain_field(const Topology& topo, const VertexColours& source, const VertexColours& target,
                     const std::vector<uint8_t>& skin, const ColourOptions& o) {
  const size_t k = source.colour.size();
  if (target.colour.size() != k || skin.size() != k || source.valid.size() != k || target.valid.size() != k)
    throw Error("colour", "source, target and skin sizes differ");
  return GainSolver(topo, k, o)(source, target, skin);
}

GainField GainSolver::operator()(const VertexColours& source, const VertexColours& target,
                                 const std::vector<uint8_t>& skin) {
  Impl& m = *impl_;
  const ColourOptions& o = m.o;
  const size_t k = m.k;
  if (source.colour.size() != k || target.colour.size() != k || skin.size() != k || source.valid.size() != k ||
      target.valid.size() != k)
    throw Error("colour", "source, target and skin sizes differ");
  GainField out;
  out.gain.assign(k, cv::Vec3f(1, 1, 1));
  std::vector<int> data;
  Eigen::VectorXd rho = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(k));
  for (size_t v = 0; v < k; ++v) {
    if (!skin[v] || !source.valid[v] || !target.valid[v]) continue;
    data.push_back(static_cast<int>(v));
    rho(static_cast<Eigen::Index>(v)) = std::log((luma(target.colour[v]) + 4.0) / (luma(source.colour[v]) + 4.0));
  }
  if (static_cast<int>(data.size()) < o.min_skin_vertices) return out;

  // μ L + ε I is fixed; the data weights change with the reweighting.
  constexpr double kRidge = 1e-3, kHuber = 0.08;  // Huber knee in log units (≈ 8 %)
  constexpr double kMaxShading = 1.6;               // the local (shading) part of the gain, at most ×/÷ this
  std::vector<double> w(data.size(), 1.0);
  Eigen::VectorXd l = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(k));
  double* values = m.a.valuePtr();
  for (int pass = 0; pass < 3; ++pass) {
    Eigen::VectorXd diag = m.degree.array() + kRidge;
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(k));
    for (size_t i = 0; i < data.size(); ++i) {
      diag(data[i]) += w[i];
      rhs(data[i]) = w[i] * rho(data[i]);
    }
    for (size_t v = 0; v < k; ++v) values[m.diag_at[v]] = diag(static_cast<Eigen::Index>(v));
    m.solver.factorize(m.a);
    if (m.solver.info() != Eigen::Success) return out;
    l = m.solver.solve(rhs);
    for (size_t i = 0; i < data.size(); ++i) {
      const double r = std::abs(l(data[i]) - rho(data[i]));
      w[i] = r <= kHuber ? 1.0 : kHuber / r;
    }
  }
  // Brightness: tone × shading, g_v = exp(l0 + s_v), l0 the median log-ratio
  // of luma over the skin, s_v the field's deviation from it within ±log 1.6.
  std::vector<double> vals;
  for (int v : data) vals.push_back(rho(v));
  const double l0 = std::clamp(median(vals), std::log(0.25), std::log(4.0));
  const double bound = std::log(kMaxShading);
  for (size_t v = 0; v < k; ++v) {
    const double g = std::exp(l0 + std::clamp(l(static_cast<Eigen::Index>(v)) - l0, -bound, bound));
    out.gain[v] = cv::Vec3f(1, 1, 1) * static_cast<float>(g);
  }
  // Colour: the chroma plane turned and scaled about grey so that the
  // brightened source skin's median chroma lands on the target's; grey stays
  // grey (eye whites, teeth), saturated colours keep their order.
  std::vector<cv::Vec3f> s_lab, t_lab;
  for (int v : data) {
    s_lab.push_back(gained(source.colour[static_cast<size_t>(v)], out.gain[static_cast<size_t>(v)][0]));
    t_lab.push_back(target.colour[static_cast<size_t>(v)]);
  }
  to_lab(s_lab);
  to_lab(t_lab);
  std::vector<double> sa, sb, ta, tb;
  for (size_t i = 0; i < s_lab.size(); ++i) {
    sa.push_back(s_lab[i][1]), sb.push_back(s_lab[i][2]);
    ta.push_back(t_lab[i][1]), tb.push_back(t_lab[i][2]);
  }
  const std::complex<double> cs(median(sa), median(sb)), ct(median(ta), median(tb));
  constexpr double kMinChroma = 3, kMaxTurn = 0.35, kMaxScale = 1.5;  // radians (≈ 20°), ×/÷
  if (std::abs(cs) >= kMinChroma && std::abs(ct) >= kMinChroma) {
    const std::complex<double> z = ct / cs;
    const double scale = std::clamp(std::abs(z), 1 / kMaxScale, kMaxScale);
    const double turn = std::clamp(std::arg(z), -kMaxTurn, kMaxTurn);
    const std::complex<double> zc = std::polar(scale, turn);
    out.chroma = cv::Vec2f(static_cast<float>(zc.real()), static_cast<float>(zc.imag()));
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
  // Each valid frame's log-gains taken once, when the window first reaches
  // it, and kept while the window holds it (a ring of 2·reach + 1 frames), not
  // once for every frame whose window holds it: 2·reach + 1 times fewer logs
  // (91 at σ = 15; this was 0.15 s of a 10 s replay on one core), the same
  // sums in the same order.
  const size_t ring = static_cast<size_t>(2 * reach + 1);
  std::vector<std::vector<double>> logs(std::min(ring, n));
  auto take_logs = [&](size_t u) {
    if (!fields[u].valid) return;
    std::vector<double>& l = logs[u % logs.size()];
    l.resize(3 * k);
    for (size_t v = 0; v < k; ++v)
      for (int c = 0; c < 3; ++c) l[3 * v + static_cast<size_t>(c)] = std::log(static_cast<double>(fields[u].gain[v][c]));
  };
  for (size_t u = 0; u < std::min(n, static_cast<size_t>(reach)); ++u) take_logs(u);
  std::vector<GainField> out(n);
  std::vector<double> sum(3 * k);
  for (size_t t = 0; t < n; ++t) {
    if (t + static_cast<size_t>(reach) < n) take_logs(t + static_cast<size_t>(reach));  // the frame entering the window
    std::fill(sum.begin(), sum.end(), 0.0);
    std::complex<double> z(0, 0);
    double wsum = 0;
    for (int d = -reach; d <= reach; ++d) {
      const long u = static_cast<long>(t) + d;
      if (u < 0 || u >= static_cast<long>(n) || !fields[static_cast<size_t>(u)].valid) continue;
      const double w = kernel[static_cast<size_t>(std::abs(d))];
      const std::vector<double>& l = logs[static_cast<size_t>(u) % logs.size()];
      for (size_t i = 0; i < 3 * k; ++i) sum[i] += w * l[i];
      const auto& f = fields[static_cast<size_t>(u)];
      z += w * std::complex<double>(f.chroma[0], f.chroma[1]);
      wsum += w;
    }
    out[t].gain.assign(k, cv::Vec3f(1, 1, 1));
    if (wsum <= 0) continue;  // no valid frame near: gains of 1
    out[t].valid = true;
    for (size_t v = 0; v < k; ++v)
      for (int c = 0; c < 3; ++c)
        out[t].gain[v][c] = static_cast<float>(std::exp(sum[3 * v + static_cast<size_t>(c)] / wsum));
    z /= wsum;
    out[t].chroma = cv::Vec2f(static_cast<float>(z.real()), static_cast<float>(z.imag()));
  }
  fields = std::move(out);
}

LogGainField log_gains(const GainField& f) {
  LogGainField l;
  l.valid = f.valid;
  l.chroma = f.chroma;
  if (!f.valid) return l;
  l.log_gain.resize(3 * f.gain.size());
  for (size_t v = 0; v < f.gain.size(); ++v)
    for (int c = 0; c < 3; ++c) l.log_gain[3 * v + static_cast<size_t>(c)] = std::log(static_cast<double>(f.gain[v][c]));
  return l;
}

GainField smoothed_gain_at(const std::vector<const LogGainField*>& window, size_t centre, double sigma) {
  const LogGainField* here = centre < window.size() ? window[centre] : nullptr;
  if (!here) throw Error("colour", "smoothed_gain_at: no frame at the centre");
  size_t k3 = 0;
  for (const LogGainField* f : window)
    if (f && f->valid) k3 = f->log_gain.size();
  GainField out;
  if (k3 == 0 || !(sigma > 0)) return out;  // nothing to smooth: the caller keeps the frame's own field
  const int reach = static_cast<int>(std::ceil(3 * sigma));
  std::vector<double> sum(k3, 0.0);
  std::complex<double> z(0, 0);
  double wsum = 0;
  for (int d = -reach; d <= reach; ++d) {
    const long u = static_cast<long>(centre) + d;
    if (u < 0 || u >= static_cast<long>(window.size())) continue;
    const LogGainField* f = window[static_cast<size_t>(u)];
    if (!f || !f->valid) continue;
    const double w = std::exp(-0.5 * d * d / (sigma * sigma));
    for (size_t i = 0; i < k3; ++i) sum[i] += w * f->log_gain[i];
    z += w * std::complex<double>(f->chroma[0], f->chroma[1]);
    wsum += w;
  }
  const size_t k = k3 / 3;
  out.gain.assign(k, cv::Vec3f(1, 1, 1));
  if (wsum <= 0) return out;  // no valid frame near: gains of 1
  out.valid = true;
  for (size_t v = 0; v < k; ++v)
    for (int c = 0; c < 3; ++c) out.gain[v][c] = static_cast<float>(std::exp(sum[3 * v + static_cast<size_t>(c)] / wsum));
  z /= wsum;
  out.chroma = cv::Vec2f(static_cast<float>(z.real()), static_cast<float>(z.imag()));
  return out;
}

GainField smoothed_gain_at(const std::vector<const GainField*>& window, size_t centre, double sigma) {
  const GainField* here = centre < window.size() ? window[centre] : nullptr;
  if (!here) throw Error("colour", "smoothed_gain_at: no frame at the centre");
  if (!(sigma > 0)) return *here;
  std::vector<LogGainField> logs(window.size());
  std::vector<const LogGainField*> w(window.size(), nullptr);
  for (size_t i = 0; i < window.size(); ++i)
    if (window[i]) logs[i] = log_gains(*window[i]), w[i] = &logs[i];
  bool any = false;
  for (const GainField* f : window) any = any || (f && f->valid);
  if (!any) return *here;
  return smoothed_gain_at(w, centre, sigma);
}

std::vector<cv::Vec3f> apply_gain(const std::vector<cv::Vec3f>& colours, const GainField& field) {
  if (colours.size() != field.gain.size()) throw Error("colour", "colours and gains differ in count");
  std::vector<cv::Vec3f> out(colours.size());
  for (size_t v = 0; v < colours.size(); ++v) out[v] = gained(colours[v], field.gain[v][0]);
  if (is_identity(field.chroma)) return out;
  to_lab(out);
  for (auto& c : out) turn_chroma(c, field.chroma);
  from_lab(out);
  for (auto& c : out)
    for (int ch = 0; ch < 3; ++ch) c[ch] = std::clamp(c[ch], 0.0f, 255.0f);
  return out;
}

void apply_gain_in_place(cv::Mat& aligned, const cv::Mat& coverage, const Topology& topo, const Eigen::Matrix2Xf& xy,
                         const GainField& gain) {
  if (aligned.empty() || aligned.type() != CV_8UC3) throw Error("colour", "aligned source is not 8-bit BGR");
  if (coverage.size() != aligned.size() || coverage.type() != CV_8U)
    throw Error("colour", "coverage is not CV_8U of the aligned source's size");
  const MeshField field = interpolate_on_mesh(topo.triangles, xy, gain.gain, aligned.size());
  if (field.box.empty()) return;
  // Brightness per pixel in float, then the chroma turn over the whole box in Lab.
  cv::Mat box(field.box.size(), CV_32FC3);
  cv::Mat touched(field.box.size(), CV_8U, cv::Scalar(0));
  aligned(field.box).convertTo(box, CV_32FC3);
  for (int y = 0; y < box.rows; ++y) {
    const auto* g = field.values.ptr<cv::Vec3f>(y);  // box-sized, as box is
    const uint8_t* d = field.drawn.ptr<uint8_t>(y);
    const uint8_t* c = coverage.ptr<uint8_t>(y + field.box.y) + field.box.x;
    auto* p = box.ptr<cv::Vec3f>(y);
    auto* m = touched.ptr<uint8_t>(y);
    for (int x = 0; x < box.cols; ++x) {
      if (!c[x] || !d[x]) continue;
      p[x] = gained(p[x], g[x][0]);
      m[x] = 255;
    }
  }
  if (!is_identity(gain.chroma)) {
    prepare_lab_tables();
    box *= 1.0 / 255.0;
    cv::cvtColor(box, box, cv::COLOR_BGR2Lab);
    for (int y = 0; y < box.rows; ++y) {
      auto* p = box.ptr<cv::Vec3f>(y);
      for (int x = 0; x < box.cols; ++x) turn_chroma(p[x], gain.chroma);
    }
    cv::cvtColor(box, box, cv::COLOR_Lab2BGR);
    box *= 255.0;
  }
  cv::Mat box8;
  box.convertTo(box8, CV_8UC3);  // saturating
  cv::Mat part = aligned(field.box);
  box8.copyTo(part, touched);
}

cv::Mat draw_gain(const cv::Mat& target, const Topology& topo, const Eigen::Matrix2Xf& xy, const GainField& gain,
                  const std::vector<uint8_t>& skin) {
  if (target.empty() || target.type() != CV_8UC3) throw Error("colour", "target is not 8-bit BGR");
  cv::Mat out = target * 0.4;
  const MeshField field = interpolate_on_mesh(topo.triangles, xy, gain.gain, target.size());
  for (int y = 0; y < field.box.height; ++y) {
    const auto* g = field.values.ptr<cv::Vec3f>(y);  // box-sized
    const uint8_t* d = field.drawn.ptr<uint8_t>(y);
    auto* p = out.ptr<cv::Vec3b>(y + field.box.y) + field.box.x;
    for (int x = 0; x < field.box.width; ++x)
      if (d[x]) {
        const auto level = cv::saturate_cast<uint8_t>(128.0f + 128.0f * std::log2(g[x][0]));
        p[x] = cv::Vec3b(level, level, level);
      }
  }
  for (size_t v = 0; v < skin.size() && v < static_cast<size_t>(xy.cols()); ++v)
    if (skin[v])
      cv::circle(out, cv::Point2f(xy(0, static_cast<Eigen::Index>(v)), xy(1, static_cast<Eigen::Index>(v))), 1,
                 cv::Scalar(0, 200, 255), cv::FILLED);
  const std::complex<double> z(gain.chroma[0], gain.chroma[1]);
  char text[96];
  std::snprintf(text, sizeof text, "chroma x%.2f %+.0f deg", std::abs(z), std::arg(z) * 180.0 / 3.14159265358979);
  cv::putText(out, text, cv::Point(8, out.rows - 10), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1,
              cv::LINE_AA);
  return out;
}

std::vector<uint8_t> skin_like(const VertexColours& colours, const std::vector<uint8_t>& skin, double min_luma_ratio,
                               double min_chroma) {
  const size_t k = colours.colour.size();
  if (colours.valid.size() != k || skin.size() != k) throw Error("colour", "colours, valid flags and skin sizes differ");
  std::vector<uint8_t> out(k, 0);
  std::vector<cv::Vec3f> lab = colours.colour;
  to_lab(lab);
  std::vector<double> l, a, b;
  for (size_t v = 0; v < k; ++v)
    if (colours.valid[v] && skin[v]) l.push_back(luma(colours.colour[v])), a.push_back(lab[v][1]), b.push_back(lab[v][2]);
  if (l.size() < 12) return out;
  auto median = [](std::vector<double> x) {
    std::nth_element(x.begin(), x.begin() + static_cast<long>(x.size() / 2), x.end());
    return x[x.size() / 2];
  };
  const double ml = median(l), ma = median(a), mb = median(b);
  std::vector<double> dev;
  for (size_t i = 0; i < a.size(); ++i) dev.push_back(std::hypot(a[i] - ma, b[i] - mb));
  const double reach = std::max(min_chroma, 3 * 1.4826 * median(dev));
  for (size_t v = 0; v < k; ++v)
    out[v] = colours.valid[v] && luma(colours.colour[v]) >= min_luma_ratio * ml &&
             std::hypot(lab[v][1] - ma, lab[v][2] - mb) <= reach;
  return out;
}

}  // namespace facebooth
