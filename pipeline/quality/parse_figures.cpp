// Figures that read the face parse (quality.h): source hair in the
// composited skin, the target's occluders kept, brow presence, specks.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/common/lab_tables.h"
#include "pipeline/quality/quality.h"

namespace facebooth {

namespace {

void check_same(const cv::Mat& image, const cv::Mat& mask, const char* what) {
  if (image.empty() || image.type() != CV_8UC3) throw Error("quality", std::string(what) + ": the frame is not 8-bit BGR");
  if (mask.size() != image.size() || mask.type() != CV_8U)
    throw Error("quality", std::string(what) + ": a mask or label map is not CV_8U of the frame's size");
}

cv::Mat lab_of(const cv::Mat& bgr) {
  prepare_lab_tables();
  cv::Mat lab;
  cv::cvtColor(bgr, lab, cv::COLOR_BGR2Lab);
  return lab;
}

constexpr uint8_t kSkin = static_cast<uint8_t>(FacePart::Skin);

double percentile(std::vector<float> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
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

// The skin's log density at this colour, lightness aside (shaded skin is
// skin), on the scale of the skin's own model.
float shaded(const ParseModel& m, const cv::Vec3b& p) {
  if (m.skin_shaded.empty()) return m.skin(p);
  return std::max(m.skin(p), m.skin_shaded(p) + m.skin.typical - m.skin_shaded.typical);
}

}  // namespace

PartCount source_hair_in_skin(const cv::Mat& result, const cv::Mat& target_labels, const cv::Mat& region,
                              const ParseModel& source, const ParseModel& target, double margin) {
  check_same(result, target_labels, "source hair");
  check_same(result, region, "source hair");
  PartCount out;
  const cv::Rect roi = cv::boundingRect(region);
  if (roi.empty() || source.skin.empty() || target.skin.empty()) return out;
  const cv::Mat lab = lab_of(result(roi));
  // The target's skin less its one-pixel edge: there the target's own hair
  // and brows blend into it.
  cv::Mat target_skin = target_labels(roi) == kSkin;
  cv::erode(target_skin, target_skin, cv::Mat());
  int64_t skin = 0;
  for (int y = 0; y < roi.height; ++y) {
    const uint8_t* r = region.ptr<uint8_t>(y + roi.y) + roi.x;
    const uint8_t* l = target_skin.ptr<uint8_t>(y);
    const cv::Vec3b* p = lab.ptr<cv::Vec3b>(y);
    for (int x = 0; x < roi.width; ++x) {
      if (!r[x] || !l[x]) continue;
      ++skin;
      if (source.hair.empty()) continue;
      // Skin at any lightness (either clip's), hair within ±64 levels of it.
      const float s = std::max(shaded(source, p[x]), shaded(target, p[x]));
      for (int dl : {0, -16, 16, -32, 32, -48, 48, -64, 64}) {
        cv::Vec3b q = p[x];
        q[0] = static_cast<uint8_t>(std::clamp(q[0] + dl, 0, 255));
        const float h = source.hair(q);
        if (h >= source.hair.floor && h > s + margin) {
          ++out.pixels;
          break;
        }
      }
    }
  }
  out.fraction = skin ? static_cast<double>(out.pixels) / static_cast<double>(skin) : 0.0;
  return out;
}

OccluderKept occluder_kept(const cv::Mat& result, const cv::Mat& target, const cv::Mat& target_labels,
                           const cv::Mat& region, const std::vector<FacePart>& parts, int tolerance) {
  check_same(result, target_labels, "occluder kept");
  check_same(result, region, "occluder kept");
  if (target.size() != result.size() || target.type() != CV_8UC3)
    throw Error("quality", "occluder kept: the target is not 8-bit BGR of the result's size");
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
      int d = 0;
      for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(a[x][c] - b[x][c]));
      kept.push_back(d <= tolerance);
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
  cv::Point2f le(0, 0), re(0, 0);
  for (int i = 0; i < 6; ++i) le += lm[static_cast<size_t>(36 + i)] / 6.0f, re += lm[static_cast<size_t>(42 + i)] / 6.0f;
  const cv::Point2f d = re - le;
  const double iod = std::hypot(d.x, d.y);
  BrowPresence out;
  if (!(iod >= 4)) return out;
  const cv::Point2f up(static_cast<float>(d.y / iod), static_cast<float>(-d.x / iod));  // towards the forehead
  auto band_of = [&](double shift, double half) {
    cv::Mat m = cv::Mat::zeros(image.size(), CV_8U);
    const cv::Point2f s = up * static_cast<float>(shift * iod);
    for (int from : {17, 22})
      cv::polylines(m, points(lm, from, from + 4, s), false, 255, 2 * std::max(1, cvRound(half * iod)) + 1);
    return m;
  };
  const cv::Mat band = band_of(-0.03, 0.09), above = band_of(0.32, 0.125);
  cv::Mat near, eyes = cv::Mat::zeros(image.size(), CV_8U);
  cv::dilate(band, near, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * cvRound(0.3 * iod) + 1, 2 * cvRound(0.3 * iod) + 1}));
  cv::fillPoly(eyes, std::vector<std::vector<cv::Point>>{points(lm, 36, 41, {0, 0}), points(lm, 42, 47, {0, 0})}, 255);
  cv::dilate(eyes, eyes, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * cvRound(0.15 * iod) + 1, 2 * cvRound(0.15 * iod) + 1}));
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

Specks count_specks(const cv::Mat& result, const cv::Mat& region, const ParseModel& source, const ParseModel& target,
                    int contrast, int max_area) {
  check_same(result, region, "specks");
  Specks out;
  const cv::Rect roi = cv::boundingRect(region);
  if (roi.empty() || source.skin.empty() || target.skin.empty()) return out;
  const cv::Mat bgr = result(roi);
  const cv::Mat lab = lab_of(bgr);
  cv::Mat median;
  cv::medianBlur(bgr, median, 5);
  cv::Mat far = cv::Mat::zeros(roi.size(), CV_8U);
  for (int y = 0; y < roi.height; ++y) {
    const uint8_t* r = region.ptr<uint8_t>(y + roi.y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      if (!r[x]) continue;
      const cv::Vec3b p = lab.at<cv::Vec3b>(y, x);
      if (!unexplained(source, p) || !unexplained(target, p)) continue;
      int d = 0;
      for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(bgr.at<cv::Vec3b>(y, x)[c] - median.at<cv::Vec3b>(y, x)[c]));
      if (d > contrast) far.at<uint8_t>(y, x) = 255;
    }
  }
  cv::Mat comp, stats, centroids;
  const int n = cv::connectedComponentsWithStats(far, comp, stats, centroids, 8, CV_32S);
  for (int k = 1; k < n; ++k) {
    const int a = stats.at<int>(k, cv::CC_STAT_AREA);
    if (a <= max_area) ++out.specks, out.pixels += a;
  }
  return out;
}

}  // namespace facebooth
