// One frame's parse (parse.h): per-pixel classes on the canvas from the
// clip's colours and the face's geometry, then occluder blobs, glasses,
// hands, the temporal bonus, and the labels back in the frame and on the mesh.
#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/parse/canvas.h"
#include "pipeline/parse/internal.h"

namespace facebooth {
namespace parse_detail {

namespace {

constexpr float kNone = -std::numeric_limits<float>::infinity();
constexpr uint8_t L(FacePart p) { return static_cast<uint8_t>(p); }

// The hairline (hairline_to_hair): darker than the forehead's median by this
// share (half of it where the pixel is a streak at least kHairlineStreak
// levels under its 0.06 IOD surroundings), within this reach of the hair (IOD).
constexpr double kHairlineDark = 0.2;
constexpr double kHairlineStreak = 6;
constexpr double kHairlineReach = 0.3;

cv::Mat ellipse_kernel(int r) { return cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * r + 1, 2 * r + 1}); }

// Distance (IOD) of every canvas pixel from the face region.
cv::Mat distance_from_face(const Canvas& c) {
  cv::Mat outside = c.face == 0, d;
  cv::distanceTransform(outside, d, cv::DIST_L2, 3);
  return d / c.ppi;
}

struct Zones {
  int upper_y, lower_y;       // above the upper lip: hair may lie on the face; below the nose: facial hair
  cv::Mat neck;               // under the chin: skin that is not the face
  cv::Mat distance;           // from the face region, IOD
  cv::Mat nose;               // nostrils and the nose's sides: dark, but the face's own
  cv::Mat eye_ring;           // lashes, liner, the lids' creases: dark, but part of the eyes
};

Zones zones(const Canvas& c) {
  Zones z;
  z.upper_y = cvRound(c.lm[51].y);
  z.lower_y = cvRound(c.lm[33].y);
  z.neck = cv::Mat::zeros(c.size, CV_8U);
  const cv::Point2f chin = c.lm[8];
  cv::rectangle(z.neck, cv::Point(cvRound(chin.x - 0.55 * c.ppi), cvRound(chin.y - 0.2 * c.ppi)),
                cv::Point(cvRound(chin.x + 0.55 * c.ppi), c.size.height), 255, cv::FILLED);
  z.distance = distance_from_face(c);
  std::vector<cv::Point> nose;
  for (int i : {29, 31, 32, 33, 34, 35}) nose.emplace_back(cvRound(c.lm[static_cast<size_t>(i)].x), cvRound(c.lm[static_cast<size_t>(i)].y));
  std::vector<cv::Point> hull;
  cv::convexHull(nose, hull);
  z.nose = cv::Mat::zeros(c.size, CV_8U);
  cv::fillConvexPoly(z.nose, hull, 255);
  cv::dilate(z.nose, z.nose, ellipse_kernel(c.len(0.08)));
  cv::dilate(c.eyes, z.eye_ring, ellipse_kernel(c.len(0.08)));
  z.eye_ring.setTo(0, c.eyes);
  return z;
}

// The likeliest class of one pixel that its place allows (see parse.h).
struct PixelScores {
  float skin, hair, facial, brows, background;
};

uint8_t best_of(const PixelScores& s, bool band) {
  uint8_t best = L(FacePart::Skin);
  float v = s.skin;
  auto take = [&](float x, FacePart p) {
    if (x > v) v = x, best = L(p);
  };
  take(s.hair, FacePart::Hair);
  take(s.facial, FacePart::FacialHair);
  take(s.background, FacePart::Background);
  if (band) take(s.brows, FacePart::Brows);
  return best;
}

void add_bonus(PixelScores& s, uint8_t previous, float bonus) {
  switch (static_cast<FacePart>(previous)) {
    case FacePart::Skin: s.skin += bonus; break;
    case FacePart::Hair: s.hair += bonus; break;
    case FacePart::FacialHair: s.facial += bonus; break;
    case FacePart::Brows: s.brows += bonus; break;
    case FacePart::Background: s.background += bonus; break;
    default: break;
  }
}

}  // namespace

// Per-pixel classes; `unexplained` marks face pixels none of the clip's colours explains.
void classify(const Canvas& c, const ParseModel& m, const cv::Mat& previous, float stickiness, cv::Mat& labels,
              cv::Mat& unexplained) {
  const Zones z = zones(c);
  labels = cv::Mat::zeros(c.size, CV_8U);
  unexplained = cv::Mat::zeros(c.size, CV_8U);
  const bool brow_model = !m.brows.empty();
  const cv::Mat brows_inner = brow_core(c);
  const float lmed = m.skin.median[0];
  for (int y = 0; y < c.size.height; ++y) {
    const cv::Vec3b* lab = c.lab.ptr<cv::Vec3b>(y);
    const uint8_t *in = c.in_frame.ptr<uint8_t>(y), *face = c.face.ptr<uint8_t>(y), *eye = c.eyes.ptr<uint8_t>(y),
                  *lip = c.lips.ptr<uint8_t>(y), *mouth = c.mouth.ptr<uint8_t>(y), *band = c.brow_band.ptr<uint8_t>(y),
                  *neck = z.neck.ptr<uint8_t>(y), *core = brows_inner.ptr<uint8_t>(y);
    const uint8_t* prev = previous.empty() ? nullptr : previous.ptr<uint8_t>(y);
    const float* dist = z.distance.ptr<float>(y);
    uint8_t* out = labels.ptr<uint8_t>(y);
    uint8_t* un = unexplained.ptr<uint8_t>(y);
    const bool upper = y < z.upper_y, lower = y > z.lower_y;
    // Hair lies on the forehead, seldom beside the eyes, hardly ever lower.
    const double v = c.v_of(y);
    const float hair_on_face = v < -0.25 ? -1.0f : v < 0.5 ? -3.0f : -5.0f;
    const uint8_t *nose = z.nose.ptr<uint8_t>(y), *ring = z.eye_ring.ptr<uint8_t>(y);
    for (int x = 0; x < c.size.width; ++x) {
      if (!in[x]) continue;
      if (eye[x]) { out[x] = L(FacePart::Eyes); continue; }
      if (mouth[x]) { out[x] = L(FacePart::Mouth); continue; }
      if (lip[x]) { out[x] = L(FacePart::Lips); continue; }
      const cv::Vec3b p = lab[x];
      const float ls = m.skin(p);
      const float lh = m.hair.empty() ? kNone : m.hair(p);
      const float lf = m.facial_hair.empty() || !lower ? kNone : m.facial_hair(p);
      const float lb = m.background.empty() ? kNone : m.background(p);
      if (face[x] && (nose[x] || ring[x])) {
        out[x] = ring[x] && ls < m.skin.floor && skin_score(m, p, ls) < m.skin.floor ? L(FacePart::Eyes) : L(FacePart::Skin);
        continue;
      }
      PixelScores s{};
      const bool in_band = face[x] && band[x];
      const float skin = skin_score(m, p, ls);
      if (face[x]) {
        s.skin = skin;
        // At a brow's outer end the hair over the temple crosses the band: there
        // hair is as likely as brow, and the likelier colour wins.
        s.hair = !upper ? kNone : in_band && !core[x] ? lh : lh + hair_on_face;
        s.facial = p[0] + 15 <= lmed ? lf - 0.7f : kNone;
        s.background = lb - 5.0f;
        s.brows = brow_model ? m.brows(p) : (ls < m.skin.floor ? 0.0f : kNone);
      } else {
        const float d = dist[x];
        s.skin = ls + (neck[x] ? -0.5f : -1.5f);
        s.hair = lh - 2.5f * d;
        s.facial = p[0] + 15 <= lmed ? lf - 0.7f - 2 * d : kNone;
        s.background = m.background.empty() ? -8.0f : lb - 2.0f * std::max(0.0f, 0.3f - d) / 0.3f;
        s.brows = kNone;
      }
      if (prev) add_bonus(s, prev[x], stickiness);
      out[x] = best_of(s, in_band);
      // Unexplained: not skin at any lightness, not hair, not facial hair, not
      // a highlight (a hand or a phone is seldom brighter than the face).
      if (face[x] && !in_band && ls < m.skin.floor - 1.0f && skin < m.skin.floor - 1.0f && p[0] <= lmed + 15 &&
          (lh == kNone || lh < m.hair.floor - 1.5f) && (lf == kNone || lf < m.facial_hair.floor))
        un[x] = 255;
    }
  }
}

std::array<double, 2> hair_above_brows(const Canvas& c, const cv::Mat& labels) {
  const cv::Mat core = brow_core(c) & c.brow_band & c.face;
  // The band's core moved up 0.03–0.25 IOD: the forehead just above the brow.
  cv::Mat above = cv::Mat::zeros(c.size, CV_8U);
  const int d0 = c.len(0.03), d1 = std::min(c.len(0.25), c.size.height - 1);
  for (int d = d0; d <= d1; ++d)
    above(cv::Rect(0, 0, c.size.width, c.size.height - d)) |= core(cv::Rect(0, d, c.size.width, c.size.height - d));
  above &= ~c.brow_band;
  above &= c.in_frame;
  std::array<double, 2> n{0, 0}, hair{0, 0};
  for (int y = 0; y < c.size.height; ++y) {
    const uint8_t *a = above.ptr<uint8_t>(y), *l = labels.ptr<uint8_t>(y);
    for (int x = 0; x < c.size.width; ++x) {
      if (!a[x]) continue;
      const auto side = static_cast<size_t>(brow_side(c, x));
      n[side] += 1;
      if (l[x] == L(FacePart::Hair)) hair[side] += 1;
    }
  }
  return {n[0] > 0 ? hair[0] / n[0] : 0.0, n[1] > 0 ? hair[1] / n[1] : 0.0};
}

// A brow under the clip's fringe: its band's Brows pixels are the fringe's tips.
void brows_to_hair(const Canvas& c, const std::array<bool, 2>& under_hair, cv::Mat& labels) {
  if (!under_hair[0] && !under_hair[1]) return;
  for (int y = 0; y < c.size.height; ++y) {
    uint8_t* l = labels.ptr<uint8_t>(y);
    for (int x = 0; x < c.size.width; ++x)
      if (l[x] == L(FacePart::Brows) && under_hair[static_cast<size_t>(brow_side(c, x))]) l[x] = L(FacePart::Hair);
  }
}

// A brow's outer end follows the brow. Over its outer core (landmarks 20 to
// 18, and 23 to 25) the brow's upper edge is fitted by a line and its
// thickness (upper to lower edge of its Brows pixels in a column) taken as
// the median; from landmark 19 (24) outwards a column keeps as Brows only
// what lies between that line less 0.03 IOD and the line plus the thickness
// and 0.03 IOD (the limit above the line holds only past landmark 18 (25):
// the arch's peak lies inside, above it) — past landmark 18 widened on both sides by a
// quarter of the way beyond it (the arch's fall). The Brows pixels outside are the
// hair over the temple, as dark as the brow and touching it (a strand up
// from the tail, the hair's edge down beside the eye, a hook under the
// brow's end): Hair. The upper edge, not the middle: a hook under the end
// drags a column's middle down, never its top.
void brow_tails_to_hair(const Canvas& c, cv::Mat& labels) {
  const int margin = c.len(0.03);
  struct Side {
    int start, from, edge, end;
  };
  for (const Side& side : {Side{20, 19, 18, 17}, Side{23, 24, 25, 26}}) {
    const cv::Point2f s = c.lm[static_cast<size_t>(side.start)], e = c.lm[static_cast<size_t>(side.edge)],
                      o = c.lm[static_cast<size_t>(side.end)];
    if (std::abs(o.x - e.x) < 1 || std::abs(e.x - s.x) < 2) continue;
    const int dir = o.x < e.x ? -1 : 1;
    const int xs0 = cvRound(s.x), xe = cvRound(e.x);
    if ((xe - xs0) * dir <= 0) continue;  // landmarks out of order (a turned head): no outer core
    // The outer core's columns: upper edge and thickness.
    std::vector<double> xs, tops;
    std::vector<int> thick;
    for (int x = xs0; x != xe + dir; x += dir) {
      if (x < 0 || x >= c.size.width) continue;
      int top = -1, bottom = -1;
      for (int y = 0; y < c.size.height; ++y)
        if (labels.at<uint8_t>(y, x) == L(FacePart::Brows) && c.brow_band.at<uint8_t>(y, x)) {
          if (top < 0) top = y;
          bottom = y;
        }
      if (top < 0) continue;
      xs.push_back(x);
      tops.push_back(top);
      thick.push_back(bottom - top);
    }
    const size_t span = static_cast<size_t>(std::abs(xe - xs0) + 1);
    if (xs.size() * 2 < span || xs.size() < 3) continue;  // no brow stroke to follow
    double mx = 0, my = 0;
    for (size_t i = 0; i < xs.size(); ++i) mx += xs[i] / static_cast<double>(xs.size()), my += tops[i] / static_cast<double>(xs.size());
    double sxy = 0, sxx = 0;
    for (size_t i = 0; i < xs.size(); ++i) sxy += (xs[i] - mx) * (tops[i] - my), sxx += (xs[i] - mx) * (xs[i] - mx);
    const double slope = sxx > 0 ? sxy / sxx : 0;
    std::nth_element(thick.begin(), thick.begin() + static_cast<long>(thick.size() / 2), thick.end());
    const double thickness = thick[thick.size() / 2];
    const int xf = cvRound(c.lm[static_cast<size_t>(side.from)].x);
    for (int x = xf; x >= 0 && x < c.size.width; x += dir) {
      const double top = my + slope * (x - mx), bend = 0.25 * std::max(0, (x - xe) * dir);
      const bool beyond = (x - xe) * dir > 0;  // past landmark 18 (25): the arch's peak lies inside, above the line
      const int y0 = static_cast<int>(std::floor(top - margin - bend)),
                y1 = static_cast<int>(std::ceil(top + thickness + margin + bend));
      for (int y = 0; y < c.size.height; ++y) {
        uint8_t& l = labels.at<uint8_t>(y, x);
        if (l == L(FacePart::Brows) && ((y < y0 && beyond) || y > y1)) l = L(FacePart::Hair);
      }
    }
  }
}

// Where the hair meets the forehead it thins into strands over skin: a band
// of pixels darker than the forehead, or thin dark lines on it (black-hat),
// between the hair and the clean skin, that a pixel's colour alone reads as
// shaded skin. The forehead's (above the brows, not beside them) dark or
// streaked Skin pixels, closed over the gaps between strands, that reach the
// hair join it, up to kHairlineReach IOD from the hair they grow out of.
// A smooth shadow (no strands, not as dark) and a frown's lines between the
// brows (not touching the hair) stay skin.
void hairline_to_hair(const Canvas& c, cv::Mat& labels) {
  float brow_top = static_cast<float>(c.size.height);
  for (size_t i = 17; i <= 26; ++i) brow_top = std::min(brow_top, c.lm[i].y);
  const int zone_bottom = std::clamp(cvRound(brow_top) - c.len(0.1), 0, c.size.height);
  if (zone_bottom == 0) return;
  cv::Mat zone = cv::Mat::zeros(c.size, CV_8U);
  zone(cv::Rect(0, 0, c.size.width, zone_bottom)).setTo(255);
  zone &= c.face;
  cv::Mat brows = labels == L(FacePart::Brows);
  cv::dilate(brows, brows, ellipse_kernel(c.len(0.08)));
  zone &= ~brows;
  const cv::Mat skin = (labels == L(FacePart::Skin)) & zone;
  cv::Mat l;
  cv::extractChannel(c.lab, l, 0);
  std::vector<uint8_t> values;
  for (int y = 0; y < zone_bottom; ++y)
    for (int x = 0; x < c.size.width; ++x)
      if (skin.at<uint8_t>(y, x)) values.push_back(l.at<uint8_t>(y, x));
  if (values.size() < static_cast<size_t>(c.len(0.3) * c.len(0.3))) return;
  std::nth_element(values.begin(), values.begin() + static_cast<long>(values.size() / 2), values.end());
  const double ref = values[values.size() / 2];
  cv::Mat streak;
  cv::morphologyEx(l, streak, cv::MORPH_BLACKHAT, ellipse_kernel(std::max(1, c.len(0.06))));
  const cv::Mat dark = (l <= ref * (1 - kHairlineDark)) | ((streak >= kHairlineStreak) & (l <= ref * (1 - 0.5 * kHairlineDark)));
  cv::Mat strands = dark & skin;
  cv::morphologyEx(strands, strands, cv::MORPH_CLOSE, ellipse_kernel(std::max(1, c.len(0.04))));
  strands &= skin;
  // Only what reaches the hair, and not far from it.
  const cv::Mat hair = labels == L(FacePart::Hair);
  cv::Mat from_hair;
  cv::distanceTransform(~hair, from_hair, cv::DIST_L2, 3);
  strands &= from_hair <= kHairlineReach * c.ppi;
  cv::Mat comp;
  const int n = cv::connectedComponents(strands, comp, 8, CV_32S);
  if (n <= 1) return;
  cv::Mat touch;
  cv::dilate(hair, touch, cv::Mat());
  std::vector<uint8_t> reaches(static_cast<size_t>(n), 0);
  for (int y = 0; y < c.size.height; ++y)
    for (int x = 0; x < c.size.width; ++x)
      if (touch.at<uint8_t>(y, x)) reaches[static_cast<size_t>(comp.at<int>(y, x))] = 1;
  for (int y = 0; y < c.size.height; ++y)
    for (int x = 0; x < c.size.width; ++x) {
      const int k = comp.at<int>(y, x);
      if (k > 0 && reaches[static_cast<size_t>(k)]) labels.at<uint8_t>(y, x) = L(FacePart::Hair);
    }
}

// Unexplained blobs of at least `min_area` IOD² inside the face: occluders.
// A blob must reach 0.1 IOD into the face: the shadow along a jaw line or
// between cheek and hair is not an occluder; a hand or a phone is.
void add_occluders(const Canvas& c, const cv::Mat& unexplained, double min_area, cv::Mat& labels) {
  cv::Mat open, interior;
  cv::morphologyEx(unexplained, open, cv::MORPH_OPEN, ellipse_kernel(c.len(0.02)));
  cv::erode(c.face, interior, ellipse_kernel(c.len(0.1)));
  cv::Mat comp, stats, centroids;
  const int n = cv::connectedComponentsWithStats(open, comp, stats, centroids, 8, CV_32S);
  const int min_px = std::max(4, static_cast<int>(min_area * c.ppi * c.ppi));
  std::vector<int> inside(static_cast<size_t>(n), 0);
  for (int y = 0; y < c.size.height; ++y)
    for (int x = 0; x < c.size.width; ++x)
      if (interior.at<uint8_t>(y, x)) ++inside[static_cast<size_t>(comp.at<int>(y, x))];
  for (int y = 0; y < c.size.height; ++y) {
    const int* k = comp.ptr<int>(y);
    uint8_t* out = labels.ptr<uint8_t>(y);
    for (int x = 0; x < c.size.width; ++x)
      if (k[x] > 0 && inside[static_cast<size_t>(k[x])] >= min_px) out[x] = L(FacePart::Occluder);
  }
}

// Rims: this frame's ridge where the clip's mean ridge is strong, in the glasses zone.
void add_glasses(const Canvas& c, const ParseModel& m, cv::Mat& labels) {
  if (!m.glasses || m.glasses_ridge.size() != c.size) return;
  cv::Mat zone = glasses_zone(c);
  zone.setTo(0, zones(c).nose);  // the nose's sides are shadow lines, not rims
  const cv::Mat ridge = ridge_map(c);
  std::vector<float> t, r;
  for (int y = 0; y < c.size.height; ++y)
    for (int x = 0; x < c.size.width; ++x)
      if (zone.at<uint8_t>(y, x)) t.push_back(m.glasses_ridge.at<float>(y, x)), r.push_back(ridge.at<float>(y, x));
  if (t.empty()) return;
  auto pct = [](std::vector<float> v, double q) {
    const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
    std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
    return v[k];
  };
  // Hysteresis: the rims (strong in the clip's mean ridge) and the fainter
  // lens edges joined to them (a rimless lower edge).
  const float p98 = pct(t, 0.98), r98 = pct(r, 0.98);
  const float strong = std::max(5.0f, 0.35f * p98), weak = std::max(3.0f, 0.15f * p98);
  const float tr = std::max(3.0f, 0.12f * r98);
  cv::Mat weak_mask = cv::Mat::zeros(c.size, CV_8U), strong_mask = cv::Mat::zeros(c.size, CV_8U);
  for (int y = 0; y < c.size.height; ++y)
    for (int x = 0; x < c.size.width; ++x) {
      const float tv = m.glasses_ridge.at<float>(y, x);
      if (!zone.at<uint8_t>(y, x) || tv < weak || ridge.at<float>(y, x) < tr) continue;
      if (tv >= strong) strong_mask.at<uint8_t>(y, x) = 255;
      if (tv >= strong || !c.brow_band.at<uint8_t>(y, x)) weak_mask.at<uint8_t>(y, x) = 255;
    }
  cv::Mat comp, bridged;
  cv::dilate(weak_mask, bridged, cv::Mat());  // one-pixel gaps along a lens edge do not cut it off
  const int n = cv::connectedComponents(bridged, comp, 8, CV_32S);
  std::vector<uint8_t> keep(static_cast<size_t>(n), 0);
  for (int y = 0; y < c.size.height; ++y)
    for (int x = 0; x < c.size.width; ++x)
      if (strong_mask.at<uint8_t>(y, x)) keep[static_cast<size_t>(comp.at<int>(y, x))] = 1;
  for (int y = 0; y < c.size.height; ++y) {
    uint8_t* out = labels.ptr<uint8_t>(y);
    for (int x = 0; x < c.size.width; ++x) {
      const int k = comp.at<int>(y, x);
      if (k == 0 || !keep[static_cast<size_t>(k)] || !weak_mask.at<uint8_t>(y, x)) continue;
      const uint8_t l = out[x];
      if (l != L(FacePart::Eyes) && l != L(FacePart::Lips) && l != L(FacePart::Mouth)) out[x] = L(FacePart::Glasses);
    }
  }
}

// Skin-coloured blobs reaching into the face from beside the jaw or the chin
// (not the neck under it), grown over the face's skin along colour edges.
void add_hands(const Canvas& c, const ParseModel& m, cv::Mat& labels) {
  const Zones z = zones(c);
  cv::Mat near_face, seeds = cv::Mat::zeros(c.size, CV_8U);
  cv::dilate(c.face, near_face, ellipse_kernel(c.len(0.04)));
  const int below_ears = cvRound(c.px(0, 0.75).y);
  for (int y = std::max(0, below_ears); y < c.size.height; ++y)
    for (int x = 0; x < c.size.width; ++x)
      if (!near_face.at<uint8_t>(y, x) && !z.neck.at<uint8_t>(y, x) && labels.at<uint8_t>(y, x) == L(FacePart::Skin) &&
          m.skin(c.lab.at<cv::Vec3b>(y, x)) >= m.skin.floor)
        seeds.at<uint8_t>(y, x) = 255;
  cv::morphologyEx(seeds, seeds, cv::MORPH_OPEN, ellipse_kernel(c.len(0.02)));
  cv::Mat touching;
  cv::dilate(c.face, touching, ellipse_kernel(c.len(0.1)));
  cv::Mat comp, stats, centroids;
  const int n = cv::connectedComponentsWithStats(seeds, comp, stats, centroids, 8, CV_32S);
  std::vector<uint8_t> keep(static_cast<size_t>(n), 0);
  for (int y = 0; y < c.size.height; ++y)
    for (int x = 0; x < c.size.width; ++x) {
      const int k = comp.at<int>(y, x);
      if (k > 0 && touching.at<uint8_t>(y, x) && stats.at<int>(k, cv::CC_STAT_AREA) >= c.len(0.2) * c.len(0.2))
        keep[static_cast<size_t>(k)] = 1;
    }
  cv::Mat hand = cv::Mat::zeros(c.size, CV_8U);
  for (int y = 0; y < c.size.height; ++y)
    for (int x = 0; x < c.size.width; ++x)
      if (keep[static_cast<size_t>(comp.at<int>(y, x))] && comp.at<int>(y, x) > 0) hand.at<uint8_t>(y, x) = 255;
  if (cv::countNonZero(hand) == 0) return;
  // Markers: 1 the hand, 2 the face's skin away from it, 3 everything that is not skin.
  cv::Mat far_from_hand, dist;
  cv::distanceTransform(hand == 0, dist, cv::DIST_L2, 3);
  far_from_hand = dist > 0.45 * c.ppi;
  // A hand's shaded side has the skin's chroma in shadow, which may have read
  // as dark hair: those pixels are left for the watershed to decide.
  auto skin_like = [&](int y, int x) {
    const uint8_t l = labels.at<uint8_t>(y, x);
    if (l == L(FacePart::Skin)) return true;
    return l == L(FacePart::Hair) && !m.skin_shaded.empty() &&
           m.skin_shaded(c.lab.at<cv::Vec3b>(y, x)) >= m.skin_shaded.floor;
  };
  cv::Mat markers = cv::Mat::zeros(c.size, CV_32S);
  for (int y = 0; y < c.size.height; ++y)
    for (int x = 0; x < c.size.width; ++x) {
      int& mk = markers.at<int>(y, x);
      if (hand.at<uint8_t>(y, x)) mk = 1;
      else if (!skin_like(y, x) || !c.in_frame.at<uint8_t>(y, x)) mk = 3;
      else if (c.face.at<uint8_t>(y, x) && far_from_hand.at<uint8_t>(y, x)) mk = 2;
    }
  cv::watershed(c.bgr, markers);
  for (int y = 0; y < c.size.height; ++y)
    for (int x = 0; x < c.size.width; ++x)
      if (markers.at<int>(y, x) == 1 && skin_like(y, x)) labels.at<uint8_t>(y, x) = L(FacePart::Occluder);
}

// The canvas labels in the frame: nearest canvas pixel of each pixel of the canvas' footprint.
cv::Mat to_frame(const Canvas& c, const cv::Mat& labels, cv::Size frame, cv::Rect& box) {
  cv::Matx23d inv;
  cv::invertAffineTransform(c.to_canvas, inv);
  std::vector<cv::Point2f> corners;
  for (cv::Point2f q : {cv::Point2f(0, 0), cv::Point2f(static_cast<float>(c.size.width), 0),
                        cv::Point2f(0, static_cast<float>(c.size.height)),
                        cv::Point2f(static_cast<float>(c.size.width), static_cast<float>(c.size.height))})
    corners.emplace_back(static_cast<float>(inv(0, 0) * q.x + inv(0, 1) * q.y + inv(0, 2)),
                         static_cast<float>(inv(1, 0) * q.x + inv(1, 1) * q.y + inv(1, 2)));
  box = cv::boundingRect(corners) & cv::Rect(0, 0, frame.width, frame.height);
  cv::Mat out = cv::Mat::zeros(frame, CV_8U);
  if (box.empty()) return out;
  cv::Matx23d m = c.to_canvas;  // roi pixel q → canvas: A (q + box.tl) + b
  m(0, 2) += m(0, 0) * box.x + m(0, 1) * box.y;
  m(1, 2) += m(1, 0) * box.x + m(1, 1) * box.y;
  cv::Mat roi = out(box);
  cv::warpAffine(labels, roi, m, box.size(), cv::INTER_NEAREST | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
  return out;
}

std::vector<uint8_t> vertex_majority(const Canvas& c, const cv::Mat& labels) {
  std::vector<uint8_t> out(c.vertices.size(), L(FacePart::Background));
  const int r = c.len(0.03);
  for (size_t v = 0; v < c.vertices.size(); ++v) {
    if (!c.visible.empty() && !c.visible[v]) continue;
    const int cx = cvRound(c.vertices[v].x), cy = cvRound(c.vertices[v].y);
    if (cx < 0 || cy < 0 || cx >= c.size.width || cy >= c.size.height) continue;
    int count[kFacePartCount] = {};
    for (int y = std::max(0, cy - r); y <= std::min(c.size.height - 1, cy + r); ++y)
      for (int x = std::max(0, cx - r); x <= std::min(c.size.width - 1, cx + r); ++x) ++count[labels.at<uint8_t>(y, x)];
    out[v] = static_cast<uint8_t>(std::max_element(count, count + kFacePartCount) - count);
  }
  return out;
}

}  // namespace parse_detail

FaceParser::FaceParser(ParseModel model, const Topology* topology, ParseOptions options)
    : model_(std::move(model)), topology_(topology), options_(options) {
  if (model_.empty()) throw Error("parse", "the clip's model is empty (build_parse_model first)");
  if (model_.pixels_per_iod != options_.pixels_per_iod)
    throw Error("parse", "the model was built at another pixels_per_iod");
}

void FaceParser::reset() { previous_.release(); }

FaceParse FaceParser::no_face(cv::Size frame_size) {
  reset();
  FaceParse p;
  p.labels = cv::Mat::zeros(frame_size, CV_8U);
  return p;
}

FaceParse FaceParser::parse(const FaceInput& face) {
  using namespace parse_detail;
  const Canvas c = make_canvas(face, topology_, options_);
  cv::Mat labels, unexplained;
  if (!previous_.empty() && previous_.size() != c.size) previous_.release();
  classify(c, model_, previous_, static_cast<float>(options_.stickiness), labels, unexplained);
  brows_to_hair(c, model_.brows_under_hair, labels);
  brow_tails_to_hair(c, labels);
  hairline_to_hair(c, labels);
  add_occluders(c, unexplained, options_.occluder_min_area, labels);
  add_glasses(c, model_, labels);
  if (options_.hands) add_hands(c, model_, labels);
  previous_ = labels;
  FaceParse p;
  p.labels = to_frame(c, labels, face.image.size(), p.box);
  p.vertex_labels = vertex_majority(c, labels);
  p.iod_px = c.iod_px;
  p.brows_under_hair = model_.brows_under_hair;
  p.valid = true;
  return p;
}

FaceParse parse_face(const ParseModel& model, const Topology* topology, const FaceInput& face,
                     const ParseOptions& options) {
  return FaceParser(model, topology, options).parse(face);
}

}  // namespace facebooth
