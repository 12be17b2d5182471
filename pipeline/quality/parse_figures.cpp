// The parse figures (parse_figures.h): source hair in the composited skin,
// the target's occluders kept, brow presence and the target's brows
// showing, specks.
#include "pipeline/quality/parse_figures.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/common/lab_tables.h"

namespace facebooth {

namespace {

void check_same(const cv::Mat& image, const cv::Mat& mask, const char* what) {
  if (image.empty() || image.type() != CV_8UC3) throw Error("quality", std::string(what) + ": the frame is not 8-bit BGR");
  if (mask.size() != image.size() || mask.type() != CV_8U)
    throw Error("quality", std::string(what) + ": a mask or label map is not CV_8U of the frame's size");
}

void check_target(const cv::Mat& result, const cv::Mat& target, const char* what) {
  if (target.size() != result.size() || target.type() != CV_8UC3)
    throw Error("quality", std::string(what) + ": the target is not 8-bit BGR of the result's size");
}

cv::Mat lab_of(const cv::Mat& bgr) {
  prepare_lab_tables();
  cv::Mat lab;
  cv::cvtColor(bgr, lab, cv::COLOR_BGR2Lab);
  return lab;
}

void prepare_marks(cv::Mat* marks, cv::Size size) {
  if (marks && (marks->size() != size || marks->type() != CV_8U)) *marks = cv::Mat::zeros(size, CV_8U);
}

constexpr uint8_t kSkin = static_cast<uint8_t>(FacePart::Skin);
constexpr uint8_t kBrows = static_cast<uint8_t>(FacePart::Brows);

double percentile(std::vector<float> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

int max_diff(const cv::Vec3b& a, const cv::Vec3b& b) {
  return std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
}

// Every class of the model that has one leaves this colour below its floor.
bool unexplained(const ParseModel& m, const cv::Vec3b& p) {
  for (const ColourModel* c : {&m.skin, &m.hair, &m.facial_hair, &m.brows, &m.background})
    if (!c->empty() && (*c)(p) >= c->floor) return false;
  return true;
}

std::vector<cv::Point> points(const std::array<cv::Point2f, 68>& lm, int from, int to, cv::Point2f shift) {
  std::vector<cv::Point> p;
  for (int i = from; i <= to; ++i) {
    const cv::Point2f q = lm[static_cast<size_t>(i)] + shift;
    p.emplace_back(cvRound(q.x), cvRound(q.y));
  }
  return p;
}

struct Eyes {
  cv::Point2f left, right, up;  // eye centres; unit normal of their line towards the forehead
  double iod = 0;
};
Eyes eyes_of(const std::array<cv::Point2f, 68>& lm) {
  Eyes e;
  for (int i = 0; i < 6; ++i)
    e.left += lm[static_cast<size_t>(36 + i)] / 6.0f, e.right += lm[static_cast<size_t>(42 + i)] / 6.0f;
  const cv::Point2f d = e.right - e.left;
  e.iod = std::hypot(d.x, d.y);
  if (e.iod > 0) e.up = cv::Point2f(static_cast<float>(d.y / e.iod), static_cast<float>(-d.x / e.iod));
  return e;
}

// The mask grown by `radius` px (a disc): a distance transform, O(pixels)
// at any radius, where a dilation by a disc costs by its area.
// Only the mask's box grown by the radius is transformed.
cv::Mat grown(const cv::Mat& mask, double radius) {
  const float r = static_cast<float>(std::max(1.0, radius));
  cv::Mat out = cv::Mat::zeros(mask.size(), CV_8U);
  const cv::Rect b = cv::boundingRect(mask);
  if (b.empty()) return out;
  const int g = static_cast<int>(std::ceil(r)) + 1;
  const cv::Rect box = cv::Rect(b.x - g, b.y - g, b.width + 2 * g, b.height + 2 * g) & cv::Rect(0, 0, mask.cols, mask.rows);
  cv::Mat d;
  cv::distanceTransform(mask(box) == 0, d, cv::DIST_L2, 3);
  out(box).setTo(255, d <= r);
  return out;
}


}  // namespace

namespace {

constexpr int kRelL = 16, kRelA = 64, kRelB = 64;

// Eye centres, their line and 0.2 IOD around the eyes: the source's irises and lids lie there.
cv::Mat eye_zone(cv::Size size, const std::array<cv::Point2f, 68>& lm) {
  const Eyes e = eyes_of(lm);
  cv::Mat m = cv::Mat::zeros(size, CV_8U);
  cv::fillPoly(m, std::vector<std::vector<cv::Point>>{points(lm, 36, 41, {0, 0}), points(lm, 42, 47, {0, 0})}, 255);
  m = grown(m, 0.2 * std::max(e.iod, 4.0));
  for (const cv::Point2f& c : {e.left, e.right})
    cv::circle(m, {cvRound(c.x), cvRound(c.y)}, std::max(2, cvRound(0.25 * e.iod)), 255, cv::FILLED);
  return m;
}

}  // namespace

HairMap::Frame HairMap::frame_of(const std::array<cv::Point2f, 68>& lm) {
  const Eyes e = eyes_of(lm);
  Frame f;
  f.iod = static_cast<float>(e.iod);
  if (!(e.iod >= 4)) return f;
  f.mid = (e.left + e.right) * 0.5f;
  f.along = (e.right - e.left) * (1.0f / f.iod);
  f.up = e.up;
  return f;
}

float HairMap::share(const Frame& f, cv::Point2f p) const {
  if (!(f.iod >= 4) || faces_ == 0) return 0;
  const cv::Point2f d = p - f.mid;
  const float u = d.dot(f.along) / f.iod, v = -d.dot(f.up) / f.iod;
  const int iu = static_cast<int>(std::floor((u + 2.0f) * 20)), iv = static_cast<int>(std::floor((v + 2.5f) * 20));
  if (iu < 0 || iu >= kU || iv < 0 || iv >= kV) return 0;
  const size_t i = static_cast<size_t>(iv * kU + iu);
  return all_[i] > 0 ? hair_[i] / all_[i] : 0.0f;
}

void HairMap::add(const cv::Mat& labels, cv::Rect box, const std::array<cv::Point2f, 68>& lm) {
  if (labels.type() != CV_8U) throw Error("quality", "hair map: the labels are not CV_8U");
  const Frame f = frame_of(lm);
  if (!(f.iod >= 4)) return;
  box &= cv::Rect(0, 0, labels.cols, labels.rows);
  // The brows' band is not hair: a dark brow's upper edge can read as hair,
  // and the new brows belong in the result.
  cv::Mat brows = cv::Mat::zeros(labels.size(), CV_8U);
  for (int from : {17, 22})
    cv::polylines(brows, points(lm, from, from + 4, f.up * (0.05f * f.iod)), false, 255,
                  2 * std::max(1, cvRound(0.15 * f.iod)) + 1);
  for (int y = box.y; y < box.y + box.height; ++y) {
    const uint8_t* l = labels.ptr<uint8_t>(y);
    const uint8_t* g = brows.ptr<uint8_t>(y);
    for (int x = box.x; x < box.x + box.width; ++x) {
      const cv::Point2f d = cv::Point2f(static_cast<float>(x), static_cast<float>(y)) - f.mid;
      const float u = d.dot(f.along) / f.iod, v = -d.dot(f.up) / f.iod;
      const int iu = static_cast<int>(std::floor((u + 2.0f) * 20)), iv = static_cast<int>(std::floor((v + 2.5f) * 20));
      if (iu < 0 || iu >= kU || iv < 0 || iv >= kV) continue;
      const size_t i = static_cast<size_t>(iv * kU + iu);
      all_[i] += 1;
      hair_[i] += l[x] == static_cast<uint8_t>(FacePart::Hair) && !g[x];
    }
  }
  ++faces_;
}

PartCount source_hair_in_skin(const cv::Mat& result, const cv::Mat& target, const cv::Mat& target_labels,
                              const cv::Mat& region, const std::array<cv::Point2f, 68>& landmarks,
                              const HairMap& source_hair, cv::Mat* marks) {
  check_same(result, target_labels, "source hair");
  check_same(result, region, "source hair");
  check_target(result, target, "source hair");
  prepare_marks(marks, result.size());
  PartCount out;
  const cv::Rect roi = cv::boundingRect(region);
  if (roi.empty() || source_hair.empty()) return out;
  const HairMap::Frame frame = HairMap::frame_of(landmarks);
  // The target's skin less its one-pixel edge (there the target's own hair
  // and brows blend into it) and less the eyes.
  cv::Mat target_skin = (target_labels(roi) == kSkin) & (region(roi) != 0);
  cv::erode(target_skin, target_skin, cv::Mat());
  target_skin.setTo(0, eye_zone(result.size(), landmarks)(roi));
  const cv::Mat lab = lab_of(result(roi));
  struct Px {
    cv::Point p;
    float share;
  };
  std::vector<Px> changed;
  std::vector<float> hl, ha, hb, sl, sa, sb;
  int64_t looked = 0;
  for (int y = 0; y < roi.height; ++y) {
    const cv::Vec3b* a = result.ptr<cv::Vec3b>(y + roi.y) + roi.x;
    const cv::Vec3b* b = target.ptr<cv::Vec3b>(y + roi.y) + roi.x;
    const uint8_t* s = target_skin.ptr<uint8_t>(y);
    for (int x = 0; x < roi.width; ++x) {
      if (!s[x]) continue;
      ++looked;
      if (max_diff(a[x], b[x]) <= 12) continue;
      const float h = source_hair.share(frame, {static_cast<float>(x + roi.x), static_cast<float>(y + roi.y)});
      changed.push_back({{x, y}, h});
      const cv::Vec3b q = lab.at<cv::Vec3b>(y, x);
      if (h >= 0.5f) hl.push_back(q[0]), ha.push_back(q[1]), hb.push_back(q[2]);
      else if (h < 0.1f) sl.push_back(q[0]), sa.push_back(q[1]), sb.push_back(q[2]);
    }
  }
  if (hl.size() < 20 || sl.size() < 20) return out;
  const cv::Vec3f mh(static_cast<float>(percentile(hl, 0.5)), static_cast<float>(percentile(ha, 0.5)),
                     static_cast<float>(percentile(hb, 0.5)));
  const cv::Vec3f ms(static_cast<float>(percentile(sl, 0.5)), static_cast<float>(percentile(sa, 0.5)),
                     static_cast<float>(percentile(sb, 0.5)));
  if (cv::norm(mh - ms) < 6) return out;  // where the source's hair lies the result shows its skin
  for (const Px& c : changed) {
    if (c.share < 0.25f) continue;
    const cv::Vec3b q = lab.at<cv::Vec3b>(c.p);
    const cv::Vec3f v(q[0], q[1], q[2]);
    if (cv::norm(v - mh) >= cv::norm(v - ms)) continue;
    ++out.pixels;
    if (marks) marks->at<uint8_t>(c.p.y + roi.y, c.p.x + roi.x) = 255;
  }
  out.fraction = looked ? static_cast<double>(out.pixels) / static_cast<double>(looked) : 0.0;
  return out;
}

OccluderKept occluder_kept(const cv::Mat& result, const cv::Mat& target, const cv::Mat& target_labels,
                           const cv::Mat& region, const std::vector<FacePart>& parts, int tolerance, cv::Mat* marks) {
  check_same(result, target_labels, "occluder kept");
  check_same(result, region, "occluder kept");
  check_target(result, target, "occluder kept");
  prepare_marks(marks, result.size());
  bool want[kFacePartCount] = {};
  for (FacePart p : parts) want[static_cast<int>(p)] = true;
  std::vector<cv::Point> px;
  std::vector<uint8_t> kept;
  for (int y = 0; y < result.rows; ++y) {
    const uint8_t* r = region.ptr<uint8_t>(y);
    const uint8_t* l = target_labels.ptr<uint8_t>(y);
    const cv::Vec3b* a = result.ptr<cv::Vec3b>(y);
    const cv::Vec3b* b = target.ptr<cv::Vec3b>(y);
    for (int x = 0; x < result.cols; ++x) {
      if (!r[x] || l[x] >= kFacePartCount || !want[l[x]]) continue;
      px.emplace_back(x, y);
      kept.push_back(max_diff(a[x], b[x]) <= tolerance);
      if (marks && !kept.back()) marks->at<uint8_t>(y, x) = 255;
    }
  }
  OccluderKept out;
  out.pixels = static_cast<int64_t>(px.size());
  if (px.empty()) return out;
  std::vector<float> xs;
  for (const auto& p : px) xs.push_back(static_cast<float>(p.x));
  const double mid = percentile(xs, 0.5);
  double n[2] = {0, 0}, k[2] = {0, 0}, all = 0;
  for (size_t i = 0; i < px.size(); ++i) {
    const int side = px[i].x < mid ? 0 : 1;
    n[side] += 1, k[side] += kept[i], all += kept[i];
  }
  out.kept = all / static_cast<double>(px.size());
  out.worst_side = std::min(n[0] > 0 ? k[0] / n[0] : 1.0, n[1] > 0 ? k[1] / n[1] : 1.0);
  return out;
}

BrowPresence brow_presence(const cv::Mat& image, const std::array<cv::Point2f, 68>& lm, const cv::Mat& labels) {
  check_same(image, labels, "brow presence");
  const Eyes e = eyes_of(lm);
  BrowPresence out;
  if (!(e.iod >= 4)) return out;
  const double iod = e.iod;
  auto band_of = [&](double shift, double half) {
    cv::Mat m = cv::Mat::zeros(image.size(), CV_8U);
    const cv::Point2f s = e.up * static_cast<float>(shift * iod);
    for (int from : {17, 22})
      cv::polylines(m, points(lm, from, from + 4, s), false, 255, 2 * std::max(1, cvRound(half * iod)) + 1);
    return m;
  };
  const cv::Mat band = band_of(-0.03, 0.09), above = band_of(0.32, 0.125);
  cv::Mat near, eyes = cv::Mat::zeros(image.size(), CV_8U);
  near = grown(band, 0.3 * iod);
  cv::fillPoly(eyes, std::vector<std::vector<cv::Point>>{points(lm, 36, 41, {0, 0}), points(lm, 42, 47, {0, 0})}, 255);
  eyes = grown(eyes, 0.15 * iod);
  const cv::Rect roi = cv::boundingRect(near | above);
  if (roi.empty()) return out;
  const cv::Mat lab = lab_of(image(roi));
  std::vector<float> skin, in_band, in_above;
  for (int y = 0; y < roi.height; ++y)
    for (int x = 0; x < roi.width; ++x) {
      const int gy = y + roi.y, gx = x + roi.x;
      const float l = lab.at<cv::Vec3b>(y, x)[0];
      if (band.at<uint8_t>(gy, gx)) in_band.push_back(l);
      else if (above.at<uint8_t>(gy, gx)) in_above.push_back(l);
      else if (near.at<uint8_t>(gy, gx) && !eyes.at<uint8_t>(gy, gx) && labels.at<uint8_t>(gy, gx) == kSkin) skin.push_back(l);
    }
  const double ref = percentile(skin, 0.5);
  out.brows = ref - percentile(in_band, 0.2);
  out.above = ref - percentile(in_above, 0.2);
  return out;
}

double brow_contrast(const cv::Mat& image, const std::array<cv::Point2f, 68>& lm, const cv::Mat& labels) {
  check_same(image, labels, "brow contrast");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const HairMap::Frame f = HairMap::frame_of(lm);
  if (!(f.iod >= 4)) return nan;
  auto uv = [&](cv::Point2f p) {
    const cv::Point2f d = p - f.mid;
    return cv::Point2f(d.dot(f.along) / f.iod, -d.dot(f.up) / f.iod);
  };
  constexpr int kStrips = 8;
  double weakest = nan;
  for (int side = 0; side < 2; ++side) {
    const int from = side == 0 ? 17 : 22, eye = side == 0 ? 36 : 42;
    float u0 = 1e9f, u1 = -1e9f, vb = 0, ve = 1e9f;
    for (int i = from; i < from + 5; ++i) {
      const cv::Point2f q = uv(lm[static_cast<size_t>(i)]);
      u0 = std::min(u0, q.x), u1 = std::max(u1, q.x), vb += q.y / 5;
    }
    for (int i = eye; i < eye + 6; ++i) ve = std::min(ve, uv(lm[static_cast<size_t>(i)]).y);
    const float top = vb - 0.45f, bottom = ve - 0.1f;
    if (!(bottom > top) || !(u1 > u0)) continue;
    // The side's box in the frame: the zone's corners.
    cv::Rect box;
    for (float u : {u0, u1})
      for (float v : {top, bottom}) {
        const cv::Point2f p = f.mid + f.along * (u * f.iod) - f.up * (v * f.iod);
        box |= cv::Rect(cvFloor(p.x), cvFloor(p.y), 2, 2);
      }
    box &= cv::Rect(0, 0, image.cols, image.rows);
    if (box.empty()) continue;
    const cv::Mat lab = lab_of(image(box));
    std::vector<float> skin, strip[kStrips];
    for (int y = 0; y < box.height; ++y)
      for (int x = 0; x < box.width; ++x) {
        const cv::Point2f q = uv(cv::Point2f(static_cast<float>(x + box.x), static_cast<float>(y + box.y)));
        if (q.x < u0 || q.x >= u1 || q.y < top || q.y > bottom) continue;
        const uint8_t l = labels.at<uint8_t>(y + box.y, x + box.x);
        if (l != kSkin && l != kBrows) continue;
        const float light = lab.at<cv::Vec3b>(y, x)[0];
        if (l == kSkin) skin.push_back(light);
        strip[std::min(kStrips - 1, static_cast<int>((q.x - u0) / (u1 - u0) * kStrips))].push_back(light);
      }
    if (skin.size() < 20) continue;
    const double ref = percentile(skin, 0.5);
    if (!(ref > 0)) continue;
    std::vector<float> c;
    for (const auto& s : strip)
      if (s.size() >= 5) c.push_back(static_cast<float>(1.0 - percentile(s, 0.1) / ref));
    if (c.size() < kStrips / 2) continue;
    const double v = percentile(c, 0.5);
    if (!(v >= weakest)) weakest = v;
  }
  return weakest;
}

double target_brows_showing(const cv::Mat& result, const cv::Mat& target, const std::array<cv::Point2f, 68>& lm,
                            const cv::Mat& target_labels, cv::Mat* marks, const std::array<bool, 2>& own_sides) {
  check_same(result, target_labels, "brows showing");
  check_target(result, target, "brows showing");
  prepare_marks(marks, result.size());
  const Eyes e = eyes_of(lm);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (!(e.iod >= 4)) return nan;
  double worst = nan;
  for (int from : {17, 22}) {
    if (own_sides[from == 17 ? 0 : 1]) continue;
    // The side's brow band, generous (the parse's Brows lie along it).
    cv::Mat band = cv::Mat::zeros(result.size(), CV_8U);
    cv::polylines(band, points(lm, from, from + 4, e.up * static_cast<float>(0.05 * e.iod)), false, 255,
                  2 * std::max(1, cvRound(0.2 * e.iod)) + 1);
    const cv::Rect roi = cv::boundingRect(band);
    if (roi.empty()) continue;
    const cv::Mat brow = (target_labels(roi) == kBrows) & band(roi);
    if (cv::countNonZero(brow) == 0) continue;
    // The skin around the brow on the eyes' side of the brow line: a
    // composite gives it the new face (above it the target's own forehead
    // may stay, where the source's hair was kept out).
    cv::Mat ring = grown(brow, 0.25 * e.iod) & (target_labels(roi) == kSkin);
    {
      cv::Point2f c(0, 0);
      for (int i = from; i < from + 5; ++i) c += lm[static_cast<size_t>(i)] / 5.0f;
      for (int y = 0; y < roi.height; ++y)
        for (int x = 0; x < roi.width; ++x)
          if ((cv::Point2f(static_cast<float>(x + roi.x), static_cast<float>(y + roi.y)) - c).dot(e.up) > 0)
            ring.at<uint8_t>(y, x) = 0;
    }
    const cv::Mat lab = lab_of(target(roi));
    std::vector<float> skin_l;
    for (int y = 0; y < roi.height; ++y)
      for (int x = 0; x < roi.width; ++x)
        if (ring.at<uint8_t>(y, x)) skin_l.push_back(lab.at<cv::Vec3b>(y, x)[0]);
    if (skin_l.size() < 10) continue;
    const double skin = percentile(skin_l, 0.5);
    double nb = 0, kb = 0, nr = 0, kr = 0;
    for (int y = 0; y < roi.height; ++y) {
      const cv::Vec3b* a = result.ptr<cv::Vec3b>(y + roi.y) + roi.x;
      const cv::Vec3b* b = target.ptr<cv::Vec3b>(y + roi.y) + roi.x;
      for (int x = 0; x < roi.width; ++x) {
        const bool kept = max_diff(a[x], b[x]) <= 6;
        if (brow.at<uint8_t>(y, x) && lab.at<cv::Vec3b>(y, x)[0] <= skin - 8) {
          nb += 1, kb += kept;
          if (kept && marks) marks->at<uint8_t>(y + roi.y, x + roi.x) = 255;
        } else if (ring.at<uint8_t>(y, x)) {
          nr += 1, kr += kept;
        }
      }
    }
    if (nb < 10 || nr < 10) continue;
    const double v = kb / nb - kr / nr;
    if (!(v <= worst)) worst = v;
  }
  return worst;
}

cv::Mat speck_zone(const cv::Mat& target_labels, const cv::Mat& region, const std::array<cv::Point2f, 68>& lm,
                   bool source_glasses) {
  if (target_labels.type() != CV_8U || region.type() != CV_8U || region.size() != target_labels.size())
    throw Error("quality", "speck zone: the labels and the region are not CV_8U of one size");
  cv::Mat zone = (target_labels == kSkin) & (region != 0);
  cv::erode(zone, zone, cv::Mat(), {-1, -1}, 2);
  const Eyes e = eyes_of(lm);
  cv::Mat features = cv::Mat::zeros(zone.size(), CV_8U);
  cv::fillPoly(features,
               std::vector<std::vector<cv::Point>>{points(lm, 36, 41, {0, 0}), points(lm, 42, 47, {0, 0}), points(lm, 48, 59, {0, 0})},
               255);
  features = grown(features, 0.2 * std::max(e.iod, 4.0));
  // The new face's eyes opened wider than the target's (a surprised source).
  for (const cv::Point2f& c : {e.left, e.right})
    cv::circle(features, {cvRound(c.x), cvRound(c.y)}, std::max(2, cvRound(0.35 * e.iod)), 255, cv::FILLED);
  // The nostrils, just above the nose's base (31–35): the new face's lie where the target's were skin.
  cv::polylines(features, points(lm, 31, 35, {0, 0}), false, 255, 2 * std::max(1, cvRound(0.15 * e.iod)) + 1);
  // A source's glasses bring their bridge and nose pads, bright metal beside the nose.
  if (source_glasses && e.iod > 0) {
    const cv::Point2f mid = (e.left + e.right) * 0.5f, along = (e.right - e.left) * (1.0f / static_cast<float>(e.iod));
    const float w = static_cast<float>(0.3 * e.iod), top = static_cast<float>(0.2 * e.iod), bottom = static_cast<float>(0.45 * e.iod);
    std::vector<cv::Point> bridge;
    for (const auto& [u, v] : {std::pair{-w, top}, std::pair{w, top}, std::pair{w, -bottom}, std::pair{-w, -bottom}}) {
      const cv::Point2f q = mid + along * u + e.up * v;
      bridge.emplace_back(cvRound(q.x), cvRound(q.y));
    }
    cv::fillConvexPoly(features, bridge, 255);
  }
  zone.setTo(0, features);
  return zone;
}


namespace {

// The median CIE a*, b* (8-bit Lab) of `image` at the points.
cv::Point2d median_chroma(const cv::Mat& image, const std::vector<cv::Point>& at) {
  cv::Mat row(1, static_cast<int>(at.size()), CV_8UC3);
  for (size_t i = 0; i < at.size(); ++i) row.at<cv::Vec3b>(0, static_cast<int>(i)) = image.at<cv::Vec3b>(at[i]);
  const cv::Mat lab = lab_of(row);
  std::vector<float> a(at.size()), b(at.size());
  for (size_t i = 0; i < at.size(); ++i) {
    const cv::Vec3b& p = lab.at<cv::Vec3b>(0, static_cast<int>(i));
    a[i] = p[1], b[i] = p[2];
  }
  return {percentile(a, 0.5), percentile(b, 0.5)};
}

}  // namespace

double skin_cast(const cv::Mat& result, const cv::Mat& target, const cv::Mat& zone, const ParseModel& source,
                 const ParseModel& target_model) {
  if (result.type() != CV_8UC3 || target.type() != CV_8UC3 || target.size() != result.size() ||
      zone.type() != CV_8U || zone.size() != result.size())
    throw Error("quality", "skin cast: the result and the target are not 8-bit BGR of one size, or the zone not CV_8U of it");
  if (source.skin.empty() || target_model.skin.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::vector<cv::Point> at;
  cv::findNonZero(zone, at);
  if (static_cast<int64_t>(at.size()) < kMinCastPixels) return std::numeric_limits<double>::quiet_NaN();
  const cv::Point2d p = median_chroma(result, at), t = median_chroma(target, at);
  // The source's tone over the same skin: its cheeks' as the target's zone is to the target's cheeks.
  const cv::Point2d s = cv::Point2d(source.skin.median[1], source.skin.median[2]) + t -
                        cv::Point2d(target_model.skin.median[1], target_model.skin.median[2]);
  const cv::Point2d st = t - s;
  const double len2 = st.dot(st);
  const double u = len2 > 0 ? std::clamp((p - s).dot(st) / len2, 0.0, 1.0) : 0.0;
  return cv::norm(p - (s + u * st));
}

Specks count_specks(const cv::Mat& result, const cv::Mat& target, const cv::Mat& zone, const ParseModel& source,
                    const ParseModel& target_model, int contrast, int max_area, cv::Mat* marks) {
  check_same(result, zone, "specks");
  check_target(result, target, "specks");
  prepare_marks(marks, result.size());
  Specks out;
  const cv::Rect box = cv::boundingRect(zone);
  if (box.empty() || source.skin.empty() || target_model.skin.empty()) return out;
  const cv::Rect roi = cv::Rect(box.x - 2, box.y - 2, box.width + 4, box.height + 4) & cv::Rect(0, 0, result.cols, result.rows);
  const cv::Mat bgr = result(roi), tgt = target(roi);
  const cv::Mat lab = lab_of(bgr);
  cv::Mat median, target_median;
  cv::medianBlur(bgr, median, 5);
  cv::medianBlur(tgt, target_median, 5);
  cv::Mat far = cv::Mat::zeros(roi.size(), CV_8U);
  for (int y = 0; y < roi.height; ++y) {
    const uint8_t* z = zone.ptr<uint8_t>(y + roi.y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      if (!z[x]) continue;
      if (max_diff(bgr.at<cv::Vec3b>(y, x), median.at<cv::Vec3b>(y, x)) <= contrast) continue;
      if (2 * max_diff(tgt.at<cv::Vec3b>(y, x), target_median.at<cv::Vec3b>(y, x)) > contrast) continue;
      const cv::Vec3b p = lab.at<cv::Vec3b>(y, x);
      if (!unexplained(source, p) || !unexplained(target_model, p)) continue;
      far.at<uint8_t>(y, x) = 255;
    }
  }
  // The pixels half as far off their median, whatever their colour: a blob
  // inside a larger such set is a piece of a line or an edge (a rim of the
  // source's glasses whose colour the models explain in parts), not a speck.
  cv::Mat loose = cv::Mat::zeros(roi.size(), CV_8U);
  for (int y = 0; y < roi.height; ++y) {
    const uint8_t* z = zone.ptr<uint8_t>(y + roi.y) + roi.x;
    for (int x = 0; x < roi.width; ++x)
      if (z[x] && 2 * max_diff(bgr.at<cv::Vec3b>(y, x), median.at<cv::Vec3b>(y, x)) > contrast)
        loose.at<uint8_t>(y, x) = 255;
  }
  cv::Mat loose_comp, loose_stats, loose_centroids;
  cv::connectedComponentsWithStats(loose, loose_comp, loose_stats, loose_centroids, 8, CV_32S);
  cv::Mat comp, stats, centroids;
  const int n = cv::connectedComponentsWithStats(far, comp, stats, centroids, 8, CV_32S);
  std::vector<uint8_t> small(static_cast<size_t>(n), 0);
  for (int k = 1; k < n; ++k) {
    const int a = stats.at<int>(k, cv::CC_STAT_AREA);
    if (a > max_area) continue;
    const int y0 = stats.at<int>(k, cv::CC_STAT_TOP), x0 = stats.at<int>(k, cv::CC_STAT_LEFT);
    int held = 0;  // the loose set holding blob k (every far pixel is a loose one)
    for (int y = y0; y < y0 + stats.at<int>(k, cv::CC_STAT_HEIGHT) && !held; ++y)
      for (int x = x0; x < x0 + stats.at<int>(k, cv::CC_STAT_WIDTH) && !held; ++x)
        if (comp.at<int>(y, x) == k) held = loose_comp.at<int>(y, x);
    if (loose_stats.at<int>(held, cv::CC_STAT_AREA) > kSpeckLineFactor * max_area) continue;
    small[static_cast<size_t>(k)] = 1;
    ++out.specks, out.pixels += a;
  }
  if (marks && out.specks)
    for (int y = 0; y < roi.height; ++y)
      for (int x = 0; x < roi.width; ++x)
        if (small[static_cast<size_t>(comp.at<int>(y, x))]) marks->at<uint8_t>(y + roi.y, x + roi.x) = 255;
  return out;
}

PartCount target_face_inside(const cv::Mat& result, const cv::Mat& target, const cv::Mat& zone, const cv::Mat& region,
                             const std::array<cv::Point2f, 68>& lm, cv::Mat* marks) {
  check_same(result, zone, "target face inside");
  check_same(result, region, "target face inside");
  check_target(result, target, "target face inside");
  prepare_marks(marks, result.size());
  PartCount out;
  const Eyes e = eyes_of(lm);
  const double iod = std::max(e.iod, 4.0);
  // The inside: the zone 0.3 IOD or more from the region's edge, below
  // 0.25 IOD above the eye line (above it the seam may run on the forehead).
  cv::Mat inside;
  cv::distanceTransform(region != 0, inside, cv::DIST_L2, 3);
  inside = (inside >= static_cast<float>(0.3 * iod)) & zone;
  const cv::Point2f mid = (e.left + e.right) * 0.5f;
  for (int y = 0; y < inside.rows; ++y) {
    uint8_t* z = inside.ptr<uint8_t>(y);
    for (int x = 0; x < inside.cols; ++x)
      if (z[x] && (cv::Point2f(static_cast<float>(x), static_cast<float>(y)) - mid).dot(e.up) > 0.25 * iod) z[x] = 0;
  }
  const cv::Rect box = cv::boundingRect(inside);
  if (box.empty()) return out;
  const int pad = cvRound(0.2 * iod) + 2;
  const cv::Rect roi = cv::Rect(box.x - pad, box.y - pad, box.width + 2 * pad, box.height + 2 * pad) &
                       cv::Rect(0, 0, result.cols, result.rows);
  // Texture: each image's lightness less its blur (σ 0.03 IOD), and how the
  // two textures agree over σ 0.06 IOD (a normalised correlation).
  cv::Mat r, t;
  cv::cvtColor(result(roi), r, cv::COLOR_BGR2GRAY);
  cv::cvtColor(target(roi), t, cv::COLOR_BGR2GRAY);
  r.convertTo(r, CV_32F);
  t.convertTo(t, CV_32F);
  const double fine = std::max(0.6, 0.03 * iod), wide = std::max(1.0, 0.06 * iod);
  cv::Mat rb, tb;
  cv::GaussianBlur(r, rb, {0, 0}, fine);
  cv::GaussianBlur(t, tb, {0, 0}, fine);
  const cv::Mat hr = r - rb, ht = t - tb;
  cv::Mat rt, rr, tt;
  cv::GaussianBlur(hr.mul(ht), rt, {0, 0}, wide);
  cv::GaussianBlur(hr.mul(hr), rr, {0, 0}, wide);
  cv::GaussianBlur(ht.mul(ht), tt, {0, 0}, wide);
  const cv::Mat in = inside(roi);
  cv::Mat shown = cv::Mat::zeros(roi.size(), CV_8U);
  for (int y = 0; y < roi.height; ++y) {
    const uint8_t* z = in.ptr<uint8_t>(y);
    const cv::Vec3b* p = result.ptr<cv::Vec3b>(y + roi.y) + roi.x;
    const cv::Vec3b* q = target.ptr<cv::Vec3b>(y + roi.y) + roi.x;
    const float *a = rt.ptr<float>(y), *b = rr.ptr<float>(y), *c = tt.ptr<float>(y);
    uint8_t* o = shown.ptr<uint8_t>(y);
    for (int x = 0; x < roi.width; ++x)
      // The target's own texture, there to be seen (≥ 1.5 levels), the
      // result's the same pixel for pixel (correlation ≥ 0.8), and its colour
      // the target's (every channel within 8 levels).
      if (z[x] && c[x] >= 2.25f && max_diff(p[x], q[x]) <= 8 && a[x] >= 0.8f * std::sqrt(b[x] * c[x])) o[x] = 255;
  }
  // A patch, not a scatter of pixels: opened by a disc of 0.04 IOD.
  const int k = std::max(3, 2 * cvRound(0.02 * iod) + 1);
  cv::morphologyEx(shown, shown, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
  out.pixels = cv::countNonZero(shown);
  if (marks) shown.copyTo((*marks)(roi));
  const int64_t looked = cv::countNonZero(in);
  out.fraction = looked > 0 ? static_cast<double>(out.pixels) / static_cast<double>(looked) : 0.0;
  return out;
}

}  // namespace facebooth
