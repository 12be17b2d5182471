// A clip's parse model (parse.h): its skin, hair, brow, facial-hair and
// background colours as smoothed Lab histograms, sampled where the mesh says
// each should be, and whether it wears glasses.
#include <cstdio>
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/parse/canvas.h"
#include "pipeline/parse/internal.h"

namespace facebooth {
namespace parse_detail {

namespace {

constexpr int kBins = ColourModel::kL * ColourModel::kA * ColourModel::kB;
// A brow lies under the hair when at least this share of the forehead just above it is hair.
constexpr double kHairAboveBrows = 0.5;

// One [1 2 1]/4 pass along an axis of the 3-D histogram (stride between neighbours, n along it).
void smooth_axis(std::vector<float>& h, int n, int stride) {
  std::vector<float> out(h.size());
  for (size_t i = 0; i < h.size(); ++i) {
    const int k = static_cast<int>(i / static_cast<size_t>(stride)) % n;
    const float c = h[i];
    const float lo = k > 0 ? h[i - static_cast<size_t>(stride)] : c;
    const float hi = k + 1 < n ? h[i + static_cast<size_t>(stride)] : c;
    out[i] = 0.25f * lo + 0.5f * c + 0.25f * hi;
  }
  h.swap(out);
}

float percentile(std::vector<float> v, double q) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

}  // namespace

ColourModel make_colour_model(const std::vector<cv::Vec3b>& samples, int l_passes, int ab_passes) {
  ColourModel m;
  if (samples.empty()) return m;
  std::vector<float> h(kBins, 0.0f);
  for (const cv::Vec3b& s : samples) h[static_cast<size_t>((s[0] >> 4) * ColourModel::kA * ColourModel::kB + (s[1] >> 3) * ColourModel::kB + (s[2] >> 3))] += 1;
  for (int i = 0; i < l_passes; ++i) smooth_axis(h, ColourModel::kL, ColourModel::kA * ColourModel::kB);
  for (int i = 0; i < ab_passes; ++i) smooth_axis(h, ColourModel::kA, ColourModel::kB), smooth_axis(h, ColourModel::kB, 1);
  const float total = static_cast<float>(samples.size());
  m.log_density.resize(kBins);
  // A small uniform share keeps every colour finite: log(1e-3 / bins) ≈ −15.2.
  for (size_t i = 0; i < h.size(); ++i) m.log_density[i] = std::log(h[i] / total + 1e-3f / kBins);
  std::vector<float> ll;
  ll.reserve(samples.size());
  std::vector<float> ch[3];
  for (const cv::Vec3b& s : samples) {
    ll.push_back(m(s));
    for (int c = 0; c < 3; ++c) ch[c].push_back(s[c]);
  }
  m.floor = percentile(ll, 0.02);
  m.typical = percentile(ll, 0.5);
  m.samples = static_cast<int>(samples.size());
  for (int c = 0; c < 3; ++c) m.median[c] = percentile(ch[c], 0.5);
  return m;
}

// Keeps the samples within a robust distance of their median (per channel:
// lightness more loosely, shading is not another class).
std::vector<cv::Vec3b> trim(const std::vector<cv::Vec3b>& s) {
  if (s.size() < 8) return s;
  std::vector<float> ch[3];
  for (const auto& p : s)
    for (int c = 0; c < 3; ++c) ch[c].push_back(p[c]);
  float med[3], sig[3];
  for (int c = 0; c < 3; ++c) {
    med[c] = percentile(ch[c], 0.5);
    std::vector<float> dev;
    for (float v : ch[c]) dev.push_back(std::abs(v - med[c]));
    sig[c] = 1.4826f * percentile(dev, 0.5);
  }
  const float lim[3] = {std::max(3.5f * sig[0], 14.0f), std::max(3.0f * sig[1], 4.0f), std::max(3.0f * sig[2], 4.0f)};
  std::vector<cv::Vec3b> out;
  for (const auto& p : s)
    if (std::abs(p[0] - med[0]) <= lim[0] && std::abs(p[1] - med[1]) <= lim[1] && std::abs(p[2] - med[2]) <= lim[2])
      out.push_back(p);
  return out;
}

void collect(const Canvas& c, const cv::Mat& mask, std::vector<cv::Vec3b>& out) {
  for (int y = 0; y < c.size.height; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    const uint8_t* f = c.in_frame.ptr<uint8_t>(y);
    const cv::Vec3b* l = c.lab.ptr<cv::Vec3b>(y);
    for (int x = 0; x < c.size.width; ++x)
      if (m[x] && f[x]) out.push_back(l[x]);
  }
}

namespace {

cv::Mat dilated(const cv::Mat& m, int r) {
  cv::Mat out;
  cv::dilate(m, out, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * r + 1, 2 * r + 1}));
  return out;
}

// The features a skin sample must keep away from.
cv::Mat features(const Canvas& c) {
  cv::Mat f = dilated(c.eyes, c.len(0.1)) | dilated(c.lips | c.mouth, c.len(0.08)) | c.brow_band;
  return f;
}

cv::Mat skin_zone(const Canvas& c) {
  cv::Mat z = rect_mask(c, -0.72, -0.3, 0.45, 0.85) | rect_mask(c, 0.3, 0.72, 0.45, 0.85) |
              rect_mask(c, -0.1, 0.1, 0.1, 0.42);
  z &= c.face;
  z.setTo(0, features(c));
  return z;
}

// A band 0.05 … 0.5 IOD above the top of the face region, over |u| < 0.6.
cv::Mat hair_band(const Canvas& c) {
  cv::Mat z = cv::Mat::zeros(c.size, CV_8U);
  const int x0 = std::max(0, cvRound(c.px(-0.6, 0).x)), x1 = std::min(c.size.width - 1, cvRound(c.px(0.6, 0).x));
  for (int x = x0; x <= x1; ++x) {
    int top = -1;
    for (int y = 0; y < c.size.height && top < 0; ++y)
      if (c.face.at<uint8_t>(y, x)) top = y;
    if (top < 0) continue;
    for (int y = std::max(0, top - c.len(0.5)); y <= top - c.len(0.05); ++y) z.at<uint8_t>(y, x) = 255;
  }
  return z;
}

cv::Mat facial_hair_zone(const Canvas& c) {
  const auto& lm = c.lm;
  cv::Mat z = cv::Mat::zeros(c.size, CV_8U);
  const float below_nose = lm[33].y + static_cast<float>(0.05 * c.ppi), above_lip = lm[51].y - static_cast<float>(0.03 * c.ppi);
  if (above_lip > below_nose)
    cv::rectangle(z, cv::Point(cvRound(lm[48].x), cvRound(below_nose)), cv::Point(cvRound(lm[54].x), cvRound(above_lip)),
                  255, cv::FILLED);
  const float below_lip = lm[57].y + static_cast<float>(0.08 * c.ppi), above_chin = lm[8].y - static_cast<float>(0.06 * c.ppi);
  if (above_chin > below_lip)
    cv::rectangle(z, cv::Point(cvRound(lm[8].x - 0.3 * c.ppi), cvRound(below_lip)),
                  cv::Point(cvRound(lm[8].x + 0.3 * c.ppi), cvRound(above_chin)), 255, cv::FILLED);
  z &= c.face;
  z.setTo(0, dilated(c.lips | c.mouth, c.len(0.04)));
  return z;
}

// Outside an ellipse about the head, above the shoulders.
cv::Mat background_zone(const Canvas& c) {
  cv::Mat z = rect_mask(c, kU0, kU1, kV0, 1.0);
  const cv::Point2f head = c.px(0, -0.4);
  cv::ellipse(z, cv::Point(cvRound(head.x), cvRound(head.y)), cv::Size(c.len(1.55), c.len(2.0)), 0, 0, 360, 0, cv::FILLED);
  z.setTo(0, dilated(c.face, c.len(0.2)));
  return z;
}

std::vector<cv::Vec3b> not_explained(const std::vector<cv::Vec3b>& s, const ColourModel& a, const ColourModel* b) {
  std::vector<cv::Vec3b> out;
  for (const auto& p : s)
    if (a(p) < a.floor && (!b || b->empty() || (*b)(p) < b->floor)) out.push_back(p);
  return out;
}

}  // namespace
}  // namespace parse_detail

ParseModel build_parse_model(const std::vector<FaceInput>& faces, const Topology* topology, const ParseOptions& options) {
  using namespace parse_detail;
  if (faces.empty()) throw Error("parse", "a model needs at least one face");
  std::vector<Canvas> canvases;
  canvases.reserve(faces.size());
  for (const FaceInput& f : faces) canvases.push_back(make_canvas(f, topology, options));
  ParseModel m;
  m.pixels_per_iod = options.pixels_per_iod;
  m.frames = static_cast<int>(faces.size());
  std::vector<cv::Vec3b> skin, band, brows, facial, bg;
  size_t band_total = 0, facial_total = 0;
  m.glasses_ridge = cv::Mat::zeros(canvases[0].size, CV_32F);
  for (const Canvas& c : canvases) {
    collect(c, skin_zone(c), skin);
    const cv::Mat ridge = ridge_map(c);
    m.glasses_ridge += ridge / static_cast<double>(canvases.size());
    m.glasses_score += glasses_score(c, ridge) / static_cast<double>(canvases.size());
  }
  const std::vector<cv::Vec3b> trimmed = trim(skin);
  m.skin = make_colour_model(trimmed, 2, 1);
  if (m.skin.samples < 30) throw Error("parse", "too little skin seen on the cheeks to model it");
  m.skin_shaded = make_colour_model(trimmed, 40, 1);
  for (const Canvas& c : canvases) {
    const size_t b0 = band.size(), f0 = facial.size();
    collect(c, hair_band(c), band);
    collect(c, facial_hair_zone(c), facial);
    band_total += band.size() - b0, facial_total += facial.size() - f0;
    collect(c, c.brow_band & c.face & brow_core(c), brows);
    collect(c, background_zone(c), bg);
  }
  const std::vector<cv::Vec3b> hair = not_explained(band, m.skin, nullptr);
  if (hair.size() >= 30 && static_cast<double>(hair.size()) >= 0.2 * static_cast<double>(band_total))
    m.hair = make_colour_model(hair, 1, 1);
  // Facial hair is darker than the skin, not just another shade of it (a
  // shaded chin is not a beard): the non-skin pixels at least 20 levels
  // darker than the skin, when they are 40 % of the zone.
  std::vector<cv::Vec3b> beard;
  for (const cv::Vec3b& p : not_explained(facial, m.skin, &m.skin_shaded))
    if (p[0] + 20 <= m.skin.median[0]) beard.push_back(p);
  if (beard.size() >= 30 && static_cast<double>(beard.size()) >= 0.4 * static_cast<double>(facial_total))
    m.facial_hair = make_colour_model(beard, 1, 1);
  std::vector<cv::Vec3b> brow = not_explained(brows, m.skin, nullptr);
  std::sort(brow.begin(), brow.end(), [](const cv::Vec3b& a, const cv::Vec3b& b) { return a[0] < b[0]; });
  brow.resize(brow.size() * 6 / 10);
  if (brow.size() >= 20) m.brows = make_colour_model(brow, 1, 1);
  const std::vector<cv::Vec3b> back = not_explained(bg, m.skin, &m.hair);
  if (back.size() >= 50) m.background = make_colour_model(back, 1, 1);
  m.glasses = m.glasses_score >= options.glasses_min_score;
  // A fringe down to the brows: hair over the forehead just above a brow in
  // the model's frames, on average over half of it (a forehead's corners
  // under the hair over a temple, beside a raised brow, stay well below).
  if (!m.hair.empty()) {
    for (const Canvas& c : canvases) {
      cv::Mat labels, unexplained;
      classify(c, m, cv::Mat(), 0.0f, labels, unexplained);
      const std::array<double, 2> h = hair_above_brows(c, labels);
      for (size_t side = 0; side < 2; ++side) m.hair_above_brows[side] += h[side] / static_cast<double>(canvases.size());
    }
    for (size_t side = 0; side < 2; ++side) m.brows_under_hair[side] = m.hair_above_brows[side] >= kHairAboveBrows;
  }
  return m;
}

std::vector<uint8_t> skin_coloured(const ParseModel& model, const std::vector<cv::Vec3f>& bgr) {
  std::vector<uint8_t> out(bgr.size(), 1);
  if (model.empty() || model.skin.empty() || bgr.empty()) return out;
  cv::Mat row(1, static_cast<int>(bgr.size()), CV_8UC3), lab;
  for (size_t i = 0; i < bgr.size(); ++i)
    row.at<cv::Vec3b>(0, static_cast<int>(i)) = cv::Vec3b(cv::saturate_cast<uint8_t>(bgr[i][0]), cv::saturate_cast<uint8_t>(bgr[i][1]),
                                                           cv::saturate_cast<uint8_t>(bgr[i][2]));
  cv::cvtColor(row, lab, cv::COLOR_BGR2Lab);
  for (size_t i = 0; i < bgr.size(); ++i) {
    const cv::Vec3b p = lab.at<cv::Vec3b>(0, static_cast<int>(i));
    const float skin = parse_detail::skin_score(model, p, model.skin(p));
    const bool hair = !model.hair.empty() && model.hair(p) > skin;
    const bool background = !model.background.empty() && model.background(p) > skin;
    out[i] = !hair && !background;
  }
  return out;
}

}  // namespace facebooth
