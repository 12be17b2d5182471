// Comparator (a), the cost of a labelling, the seam metrics of `facebooth
// eval`, colour sampling and the default core.
#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <string>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/seam/seam_energy.h"

namespace facebooth {

using namespace seam_detail;

SeamLabels mask_seam(const SeamProblem& problem) {
  const Energy en = build_energy(problem);
  // flatten() enforces the fixed labels: active and not target_hard → source.
  const std::vector<uint8_t> flat = flatten(en, problem.active);
  SeamLabels out;
  out.source = unflatten(en, flat);
  out.lambda = en.lambda;
  out.cut_cost = cut_cost(en, flat);
  return out;
}

double seam_cost(const SeamProblem& problem, const std::vector<std::vector<uint8_t>>& source, double* lambda) {
  const Energy en = build_energy(problem);
  if (lambda) *lambda = en.lambda;
  return cut_cost(en, flatten(en, source));
}

namespace {
void check_labels(const SeamProblem& p, const SeamLabels& l) {
  validate(p);
  if (l.source.size() != p.source.size())
    throw Error("seam labels", std::to_string(l.source.size()) + " frames for a problem of " +
                               std::to_string(p.source.size()));
  for (const auto& f : l.source)
    if (f.size() != size_t(p.vertex_count)) throw Error("seam labels", "a frame does not hold K labels");
}
}  // namespace

double seam_colour_difference(const SeamProblem& p, const SeamLabels& l) {
  check_labels(p, l);
  const auto edges = unique_edges(p);
  double sum = 0;
  size_t count = 0;
  std::vector<uint8_t> seam(p.vertex_count);
  for (size_t t = 0; t < p.source.size(); ++t) {
    std::fill(seam.begin(), seam.end(), 0);
    const auto& lab = l.source[t];
    for (const auto& e : edges)
      if (bool(lab[e[0]]) != bool(lab[e[1]])) seam[lab[e[0]] ? e[0] : e[1]] = 1;
    for (int i = 0; i < p.vertex_count; ++i)
      if (seam[i]) {
        sum += cv::norm(cv::Vec3d(p.source[t][i]) - cv::Vec3d(p.target[t][i]));
        ++count;
      }
  }
  return count ? sum / double(count) : std::numeric_limits<double>::quiet_NaN();
}

double label_change_rate(const SeamProblem& p, const SeamLabels& l) {
  check_labels(p, l);
  double sum = 0;
  size_t pairs = 0;
  for (size_t t = 0; t + 1 < p.source.size(); ++t) {
    size_t both = 0, changed = 0;
    for (int i = 0; i < p.vertex_count; ++i) {
      if (!p.active[t][i] || !p.active[t + 1][i]) continue;
      ++both;
      changed += bool(l.source[t][i]) != bool(l.source[t + 1][i]);
    }
    if (both == 0) continue;
    sum += double(changed) / double(both);
    ++pairs;
  }
  return pairs ? sum / double(pairs) : 0.0;
}

std::vector<cv::Vec3f> sample_colours(const cv::Mat& bgr, const Eigen::Matrix2Xf& xy) {
  if (bgr.type() != CV_8UC3 || bgr.empty()) throw Error("sample_colours", "image is not 8-bit BGR");
  std::vector<cv::Vec3f> out(xy.cols());
  const float w1 = float(bgr.cols - 1), h1 = float(bgr.rows - 1);
  for (Eigen::Index k = 0; k < xy.cols(); ++k) {
    const float x = std::clamp(xy(0, k), 0.0f, w1), y = std::clamp(xy(1, k), 0.0f, h1);
    const int x0 = std::min(int(x), bgr.cols - 1), y0 = std::min(int(y), bgr.rows - 1);
    const int x1 = std::min(x0 + 1, bgr.cols - 1), y1 = std::min(y0 + 1, bgr.rows - 1);
    const float fx = x - float(x0), fy = y - float(y0);
    const auto& a = bgr.at<cv::Vec3b>(y0, x0);
    const auto& b = bgr.at<cv::Vec3b>(y0, x1);
    const auto& c = bgr.at<cv::Vec3b>(y1, x0);
    const auto& d = bgr.at<cv::Vec3b>(y1, x1);
    for (int ch = 0; ch < 3; ++ch)
      out[k][ch] = (1 - fy) * ((1 - fx) * a[ch] + fx * b[ch]) + fy * ((1 - fx) * c[ch] + fx * d[ch]);
  }
  return out;
}

std::vector<int32_t> default_core(const FaceModel& model) {
  const Topology& topo = model.topology();
  std::set<int32_t> near_boundary(topo.boundary_loop.begin(), topo.boundary_loop.end());
  const std::set<int32_t> loop = near_boundary;
  for (const auto& t : topo.triangles)
    if (loop.count(t[0]) || loop.count(t[1]) || loop.count(t[2])) near_boundary.insert(t.begin(), t.end());
  const Eigen::VectorXf f = model.face(model.mean());
  auto at = [&](int32_t v) { return cv::Point2f(f(3 * v), f(3 * v + 1)); };
  std::vector<cv::Point2f> features, hull;
  for (int l = 17; l <= 67; ++l) features.push_back(at(topo.landmarks[l]));
  // Above the brows by half the brow-to-eye distance, so the seam passes over
  // forehead skin, not along the brows' edge (model +y is up).
  const float lift = 0.5f * static_cast<float>(cv::norm(at(topo.landmarks[19]) - at(topo.landmarks[37])) +
                                               cv::norm(at(topo.landmarks[24]) - at(topo.landmarks[44])));
  for (int l = 17; l <= 26; ++l) features.push_back(at(topo.landmarks[l]) + cv::Point2f(0, 0.25f * lift));
  cv::convexHull(features, hull);
  std::vector<int32_t> core;
  for (int32_t v = 0; v < model.vertex_count(); ++v)
    if (!near_boundary.count(v) && cv::pointPolygonTest(hull, at(v), false) >= 0) core.push_back(v);
  return core;
}

namespace {

cv::Point2f mean_of(const std::array<cv::Point2f, 68>& lm, int first, int last) {
  cv::Point2f m(0, 0);
  for (int l = first; l <= last; ++l) m += lm[static_cast<size_t>(l)];
  return m * (1.0f / static_cast<float>(last - first + 1));
}

// Luminance (BT.601) at (x, y), bilinear; -1 off the image.
double luminance(const cv::Mat& img, double x, double y) {
  if (!(x >= 0 && y >= 0 && x <= img.cols - 1 && y <= img.rows - 1)) return -1;
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, img.cols - 1), y1 = std::min(y0 + 1, img.rows - 1);
  const double fx = x - x0, fy = y - y0;
  auto lum = [&](int xx, int yy) {
    const cv::Vec3b p = img.at<cv::Vec3b>(yy, xx);
    return 0.114 * p[0] + 0.587 * p[1] + 0.299 * p[2];
  };
  return (1 - fy) * ((1 - fx) * lum(x0, y0) + fx * lum(x1, y0)) + fy * ((1 - fx) * lum(x0, y1) + fx * lum(x1, y1));
}

}  // namespace

std::array<cv::Point2f, 10> brow_tops(const cv::Mat& image, const std::array<cv::Point2f, 68>& lm) {
  if (image.empty() || image.type() != CV_8UC3) throw Error("brow tops", "the frame is empty or not BGR");
  std::array<cv::Point2f, 10> out{};
  for (int l = 17; l <= 26; ++l) {
    const int side = l <= 21 ? 0 : 1;
    const cv::Point2f ref = lm[static_cast<size_t>(l)];
    out[static_cast<size_t>(l - 17)] = ref;
    const cv::Point2f up = mean_of(lm, 17 + 5 * side, 21 + 5 * side) - mean_of(lm, 36 + 6 * side, 41 + 6 * side);
    const double be = cv::norm(up);
    if (!(be > 2) || !std::isfinite(be)) continue;
    const double ax = up.x / be, ay = up.y / be;  // unit, eye to brow
    // Samples from 0.3 brow-to-eye distances below the landmark to 1.6 above, 1 px apart.
    const int lo = -static_cast<int>(std::lround(0.3 * be)), hi = static_cast<int>(std::lround(1.6 * be));
    std::vector<double> prof;
    bool inside = true;
    for (int s = lo; s <= hi && inside; ++s) {
      double sum = 0;
      for (int a = -2; a <= 2; ++a) {
        const double v = luminance(image, ref.x + s * ax - a * ay, ref.y + s * ay + a * ax);
        if (v < 0) inside = false;
        sum += v;
      }
      prof.push_back(sum / 5);
    }
    if (!inside || prof.size() < 8) continue;
    const size_t up_to = static_cast<size_t>(std::lround(0.8 * be) - lo);  // the brow: no higher than 0.8 above
    size_t dark = 0;
    for (size_t i = 0; i <= std::min(up_to, prof.size() - 1); ++i)
      if (prof[i] < prof[dark]) dark = i;
    const double forehead = *std::max_element(prof.begin() + static_cast<long>(dark), prof.end());
    if (forehead - prof[dark] < 12) continue;
    const double half = prof[dark] + 0.5 * (forehead - prof[dark]);
    size_t top = dark;
    while (top + 1 < prof.size() && prof[top] < half) ++top;
    // Not a brow: the dark never ends (hair over a temple above a brow tail),
    // or it is thicker than a brow could be.
    if (prof[top] < half || static_cast<double>(top - dark) > 0.6 * be) continue;
    const double s = static_cast<double>(static_cast<long>(top) + lo);
    if (s > 0)
      out[static_cast<size_t>(l - 17)] =
          cv::Point2f(static_cast<float>(ref.x + s * ax), static_cast<float>(ref.y + s * ay));
  }
  return out;
}

std::vector<int32_t> target_feature_core(const Eigen::Matrix2Xf& xy, const std::vector<uint8_t>& allowed,
                                         const std::array<cv::Point2f, 68>& lm, float brow_lift,
                                         const std::vector<cv::Point2f>& more) {
  if (allowed.size() != static_cast<size_t>(xy.cols())) throw Error("seam problem", "allowed flags do not match the vertices");
  std::vector<cv::Point2f> features, hull;
  for (int l = 17; l <= 67; ++l) features.push_back(lm[static_cast<size_t>(l)]);
  for (int side = 0; side < 2; ++side) {  // each brow lifted away from its eye
    const cv::Point2f up =
        brow_lift * (mean_of(lm, 17 + 5 * side, 21 + 5 * side) - mean_of(lm, 36 + 6 * side, 41 + 6 * side));
    for (int l = 17 + 5 * side; l <= 21 + 5 * side; ++l) features.push_back(lm[static_cast<size_t>(l)] + up);
  }
  features.insert(features.end(), more.begin(), more.end());
  cv::convexHull(features, hull);
  std::vector<int32_t> core;
  for (Eigen::Index v = 0; v < xy.cols(); ++v)
    if (allowed[static_cast<size_t>(v)] && cv::pointPolygonTest(hull, cv::Point2f(xy(0, v), xy(1, v)), false) >= 0)
      core.push_back(static_cast<int32_t>(v));
  return core;
}

std::vector<uint8_t> occluded_from_outside(const Topology& topo, const std::vector<uint8_t>& looks_like_skin,
                                           const std::vector<uint8_t>& skin, const std::vector<int32_t>& features) {
  return occluded_from_outside(topo, mesh_edges(topo), looks_like_skin, skin, features);
}

std::vector<uint8_t> occluded_from_outside(const Topology& topo, const std::vector<std::array<int32_t, 2>>& edges,
                                           const std::vector<uint8_t>& looks_like_skin, const std::vector<uint8_t>& skin,
                                           const std::vector<int32_t>& features) {
  const size_t k = looks_like_skin.size();
  if (skin.size() != k) throw Error("seam problem", "skin flags do not match the vertices");
  std::vector<uint8_t> walkable = skin;
  {
    std::vector<uint8_t> loop(k, 0);
    for (int32_t v : topo.boundary_loop)
      if (static_cast<size_t>(v) < k) loop[static_cast<size_t>(v)] = 1;
    for (const auto& t : topo.triangles)
      if (loop[static_cast<size_t>(t[0])] || loop[static_cast<size_t>(t[1])] || loop[static_cast<size_t>(t[2])])
        for (int32_t v : t) walkable[static_cast<size_t>(v)] = 1;
    for (int32_t v : features)
      if (v >= 0 && static_cast<size_t>(v) < k) walkable[static_cast<size_t>(v)] = 0;
  }
  std::vector<std::vector<int32_t>> next(k);
  for (const auto& e : edges) {
    if (e[0] < 0 || e[1] < 0 || static_cast<size_t>(e[0]) >= k || static_cast<size_t>(e[1]) >= k)
      throw Error("seam problem", "an edge's vertex is out of range");
    next[static_cast<size_t>(e[0])].push_back(e[1]);
    next[static_cast<size_t>(e[1])].push_back(e[0]);
  }
  std::vector<uint8_t> out(k, 0);
  std::vector<int32_t> todo;
  for (int32_t v : topo.boundary_loop)
    if (static_cast<size_t>(v) < k && !looks_like_skin[static_cast<size_t>(v)] && !out[static_cast<size_t>(v)])
      out[static_cast<size_t>(v)] = 1, todo.push_back(v);
  while (!todo.empty()) {
    const int32_t v = todo.back();
    todo.pop_back();
    for (int32_t u : next[static_cast<size_t>(v)]) {
      const size_t w = static_cast<size_t>(u);
      if (!out[w] && walkable[w] && !looks_like_skin[w]) out[w] = 1, todo.push_back(u);
    }
  }
  return out;
}

void majority_in_time(std::vector<std::vector<uint8_t>>& flags, int reach) {
  if (reach <= 0) return;
  const long n = static_cast<long>(flags.size());
  std::vector<std::vector<uint8_t>> out(flags.size());
  for (long t = 0; t < n; ++t) {
    const std::vector<uint8_t>& here = flags[static_cast<size_t>(t)];
    if (here.empty()) continue;
    std::vector<int> votes(here.size(), 0);
    int frames = 0;
    for (long u = std::max(0L, t - reach); u <= std::min(n - 1, t + reach); ++u) {
      const std::vector<uint8_t>& f = flags[static_cast<size_t>(u)];
      if (f.size() != here.size()) continue;
      ++frames;
      for (size_t v = 0; v < f.size(); ++v) votes[v] += f[v] != 0;
    }
    out[static_cast<size_t>(t)].resize(here.size());
    for (size_t v = 0; v < here.size(); ++v) out[static_cast<size_t>(t)][v] = 2 * votes[v] > frames;
  }
  flags = std::move(out);
}

}  // namespace facebooth
