// The streaming quality evaluator (quality.h): per-frame figures now, the
// ones that need both references (identity, colour artefacts) in finish().
#include "pipeline/quality/quality.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/common/lab_tables.h"

namespace facebooth {

namespace {

constexpr double kPsnrCap = 100;  // dB: identical 8-bit images

cv::Rect bounding_rect_of(const cv::Mat& mask, int margin) {
  const cv::Rect r = cv::boundingRect(mask);
  if (r.empty()) return r;
  const cv::Rect grown(r.x - margin, r.y - margin, r.width + 2 * margin, r.height + 2 * margin);
  return grown & cv::Rect(0, 0, mask.cols, mask.rows);
}

void check_face(const FaceFrame& f, const char* what) {
  if (f.image.type() != CV_8UC3) throw Error("quality", std::string(what) + " frame is not 8-bit BGR");
  if (!f.mask.empty() && (f.mask.type() != CV_8U || f.mask.size() != f.image.size()))
    throw Error("quality", std::string(what) + " face mask is not CV_8U of the frame's size");
}

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

QualityMeter::QualityMeter(const QualityOptions& options, const FaceDescriptorNet* net) : o_(options), net_(net) {
  if (o_.colour_bins < 2 || o_.colour_bins > 64) throw Error("quality", "colour_bins must be 2..64");
  if (o_.identity_stride < 0) throw Error("quality", "identity_stride must be ≥ 0");
  const size_t n = static_cast<size_t>(o_.colour_bins) * static_cast<size_t>(o_.colour_bins * o_.colour_bins);
  source_.count.assign(n, 0);
  target_.count.assign(n, 0);
}

void QualityMeter::add_colours(Colours& c, const cv::Mat& image, const cv::Mat& mask) const {
  const cv::Rect roi = bounding_rect_of(mask, 0);
  if (roi.empty()) return;
  cv::Mat lab;
  prepare_lab_tables();
  cv::cvtColor(image(roi), lab, cv::COLOR_BGR2Lab);
  const int b = o_.colour_bins;
  for (int y = 0; y < roi.height; ++y) {
    const auto* p = lab.ptr<cv::Vec3b>(y);
    const uint8_t* m = mask.ptr<uint8_t>(y + roi.y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      if (!m[x]) continue;
      const int i = ((p[x][0] * b >> 8) * b + (p[x][1] * b >> 8)) * b + (p[x][2] * b >> 8);
      c.count[static_cast<size_t>(i)] += 1;
      c.pixels += 1;
    }
  }
}

std::vector<uint8_t> QualityMeter::present(const Colours& c) const {
  const int b = o_.colour_bins;
  std::vector<uint8_t> out(c.count.size(), 0);
  const double min_count = std::max(1.0, o_.colour_min_fraction * c.pixels);
  for (int l = 0; l < b; ++l)
    for (int a = 0; a < b; ++a)
      for (int bb = 0; bb < b; ++bb) {
        if (c.count[static_cast<size_t>((l * b + a) * b + bb)] < min_count) continue;
        for (int dl = std::max(0, l - 1); dl <= std::min(b - 1, l + 1); ++dl)
          for (int da = std::max(0, a - 1); da <= std::min(b - 1, a + 1); ++da)
            for (int db = std::max(0, bb - 1); db <= std::min(b - 1, bb + 1); ++db)
              out[static_cast<size_t>((dl * b + da) * b + db)] = 1;
      }
  return out;
}

void QualityMeter::add_source_face(const FaceFrame& f, bool reference) {
  check_face(f, "source");
  if (!f.mask.empty()) add_colours(source_, f.image, f.mask);
  if (reference && net_ && f.landmarks) source_refs_.push_back(net_->describe(f.image, *f.landmarks));
}

void QualityMeter::add_target_face(const FaceFrame& f, bool reference) {
  check_face(f, "target");
  if (!f.mask.empty()) add_colours(target_, f.image, f.mask);
  if (reference && net_ && f.landmarks) target_refs_.push_back(net_->describe(f.image, *f.landmarks));
}

cv::Mat QualityMeter::face_zone(const cv::Mat& mask, const std::optional<std::array<cv::Point2f, 68>>& landmarks) {
  cv::Mat zone = mask.clone();
  if (landmarks) {
    std::vector<cv::Point> pts, hull;
    for (const auto& p : *landmarks) pts.emplace_back(cvRound(p.x), cvRound(p.y));
    cv::convexHull(pts, hull);
    cv::fillConvexPoly(zone, hull, 255);
  }
  const cv::Rect box = cv::boundingRect(zone);
  if (box.empty()) return zone;
  const int r = std::max(8, cvRound(0.05 * std::hypot(box.width, box.height)));
  const cv::Rect roi = cv::Rect(box.x - r, box.y - r, box.width + 2 * r, box.height + 2 * r) & cv::Rect({}, zone.size());
  cv::Mat grown;  // only around the face: the kernel is ~35 px wide
  cv::dilate(zone(roi), grown, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * r + 1, 2 * r + 1}));
  grown.copyTo(zone(roi));
  return zone;
}

cv::Mat QualityMeter::hole_zone(const cv::Mat& mask, const std::optional<std::array<cv::Point2f, 68>>& landmarks) {
  cv::Mat zone = mask.clone();
  if (!landmarks || zone.empty()) return zone;
  const auto& lm = *landmarks;
  // Each eye (36–41, 42–47) and the inner lips (60–67), grown by half the
  // eye's width: the source's pupils and open mouth land about there.
  const float eye_w = 0.5f * static_cast<float>(cv::norm(lm[39] - lm[36]) + cv::norm(lm[45] - lm[42]));
  const int grow = std::max(2, cvRound(0.5f * eye_w));
  cv::Mat out = cv::Mat::zeros(zone.size(), CV_8U);
  for (const auto& [from, to] : {std::pair{36, 41}, std::pair{42, 47}, std::pair{60, 67}}) {
    std::vector<cv::Point> pts, hull;
    for (int i = from; i <= to; ++i) pts.emplace_back(cvRound(lm[static_cast<size_t>(i)].x), cvRound(lm[static_cast<size_t>(i)].y));
    cv::convexHull(pts, hull);
    cv::fillConvexPoly(out, hull, 255);
  }
  cv::dilate(out, out, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * grow + 1, 2 * grow + 1}));
  zone.setTo(0, out);
  return zone;
}

int64_t QualityMeter::count_uncovered(const cv::Mat& result, const cv::Mat& target, const cv::Mat& mask) {
  const cv::Rect roi = bounding_rect_of(mask, 0);
  if (roi.empty()) return 0;
  cv::Mat luma;
  cv::cvtColor(target(roi), luma, cv::COLOR_BGR2GRAY);
  int64_t n = 0;
  for (int y = 0; y < roi.height; ++y) {
    const auto* r = result.ptr<cv::Vec3b>(y + roi.y) + roi.x;
    const uint8_t* m = mask.ptr<uint8_t>(y + roi.y) + roi.x;
    const uint8_t* l = luma.ptr<uint8_t>(y);
    for (int x = 0; x < roi.width; ++x)
      n += m[x] && r[x][0] <= 8 && r[x][1] <= 8 && r[x][2] <= 8 && l[x] >= 40;
  }
  return n;
}

double QualityMeter::seam_visibility(const cv::Mat& result, const cv::Mat& target, const cv::Mat& zone) const {
  return seam_visibility(result, target, zone, nullptr);
}

double QualityMeter::seam_visibility(const cv::Mat& result, const cv::Mat& target, const cv::Mat& zone,
                                     cv::Mat* edge_step) const {
  const int w = 3;  // window half-size: 3 px each side of the edge
  const cv::Rect roi = bounding_rect_of(zone, w + 2);
  if (edge_step) *edge_step = cv::Mat::zeros(result.size(), CV_32F);
  if (roi.empty()) return 0;
  cv::Mat d;
  cv::subtract(result(roi), target(roi), d, cv::noArray(), CV_32F);
  cv::Mat changed(roi.size(), CV_8U);
  for (int y = 0; y < roi.height; ++y) {
    const auto* p = d.ptr<cv::Vec3f>(y);
    uint8_t* c = changed.ptr<uint8_t>(y);
    for (int x = 0; x < roi.width; ++x) {
      const float m = std::max({std::abs(p[x][0]), std::abs(p[x][1]), std::abs(p[x][2])});
      c[x] = m > static_cast<float>(o_.changed_level) ? 255 : 0;
    }
  }
  cv::morphologyEx(changed, changed, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  cv::morphologyEx(changed, changed, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  cv::bitwise_and(changed, zone(roi), changed);
  std::vector<std::vector<cv::Point>> outer;
  cv::findContours(changed, outer, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  if (outer.empty()) return 0;
  cv::Mat inside = cv::Mat::zeros(roi.size(), CV_8U);
  cv::drawContours(inside, outer, -1, 255, cv::FILLED);  // holes filled: only the outer edge is a seam
  cv::Mat eroded, edge;
  cv::erode(inside, eroded, cv::getStructuringElement(cv::MORPH_CROSS, {3, 3}));  // frame edge does not count
  cv::subtract(inside, eroded, edge);
  cv::Mat in_f, out_f;
  inside.convertTo(in_f, CV_32F, 1.0 / 255);
  out_f = 1.0f - in_f;
  cv::Mat d_in, d_out, s_in, s_out, n_in, n_out;
  std::vector<cv::Mat> ch;
  cv::split(d, ch);
  std::vector<cv::Mat> ch_in(3), ch_out(3);
  for (int c = 0; c < 3; ++c) {
    cv::multiply(ch[static_cast<size_t>(c)], in_f, ch_in[static_cast<size_t>(c)]);
    cv::multiply(ch[static_cast<size_t>(c)], out_f, ch_out[static_cast<size_t>(c)]);
  }
  cv::merge(ch_in, d_in);
  cv::merge(ch_out, d_out);
  const cv::Size k(2 * w + 1, 2 * w + 1);
  cv::boxFilter(d_in, s_in, -1, k, {-1, -1}, false, cv::BORDER_CONSTANT);
  cv::boxFilter(d_out, s_out, -1, k, {-1, -1}, false, cv::BORDER_CONSTANT);
  cv::boxFilter(in_f, n_in, -1, k, {-1, -1}, false, cv::BORDER_CONSTANT);
  cv::boxFilter(out_f, n_out, -1, k, {-1, -1}, false, cv::BORDER_CONSTANT);
  double sum = 0;
  int64_t n = 0;
  for (int y = 0; y < roi.height; ++y) {
    const uint8_t* e = edge.ptr<uint8_t>(y);
    const auto* si = s_in.ptr<cv::Vec3f>(y);
    const auto* so = s_out.ptr<cv::Vec3f>(y);
    const float* ni = n_in.ptr<float>(y);
    const float* no = n_out.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x) {
      if (!e[x] || ni[x] < 0.5f || no[x] < 0.5f) continue;
      const cv::Vec3f step = si[x] / ni[x] - so[x] / no[x];
      const double v = std::sqrt(static_cast<double>(step.dot(step)));
      sum += v;
      ++n;
      if (edge_step) edge_step->at<float>(y + roi.y, x + roi.x) = static_cast<float>(v);
    }
  }
  return n ? sum / static_cast<double>(n) : 0;
}

void QualityMeter::add_result(const cv::Mat& result, const FaceFrame& target) {
  check_face(target, "target");
  if (result.type() != CV_8UC3 || result.size() != target.image.size())
    throw Error("quality", "result frame " + std::to_string(frames_) + " is not 8-bit BGR of the target's size");
  const int64_t t = frames_++;
  const cv::Size size = result.size();
  const bool face = !target.mask.empty() && cv::countNonZero(target.mask) > 0;
  const cv::Mat mask = face ? target.mask : cv::Mat::zeros(size, CV_8U);

  // Background: outside the face zone, squared errors pooled.
  const cv::Mat zone = face ? face_zone(mask, target.landmarks) : cv::Mat::zeros(size, CV_8U);
  {
    double sq = 0, n = 0;
    for (int y = 0; y < size.height; ++y) {
      const auto* a = result.ptr<cv::Vec3b>(y);
      const auto* b = target.image.ptr<cv::Vec3b>(y);
      const uint8_t* z = zone.ptr<uint8_t>(y);
      for (int x = 0; x < size.width; ++x) {
        if (z[x]) continue;
        for (int c = 0; c < 3; ++c) {
          const double e = static_cast<double>(a[x][c]) - b[x][c];
          sq += e * e;
        }
        n += 3;
      }
    }
    if (n > 0) {
      bg_sq_ += sq, bg_n_ += n;
      const double p = sq == 0 ? kPsnrCap : std::min(kPsnrCap, 10 * std::log10(255.0 * 255.0 / (sq / n)));
      if (p < bg_min_) bg_min_ = p, bg_worst_ = t;
    }
  }

  if (o_.flicker) flicker_.add(target.image, {result}, mask);  // on the face's crop, as replay measures it
  if (!face) return;
  ++face_frames_;
  psnr_face_sum_ += std::min(kPsnrCap, psnr_inside(result, target.image, mask));

  ResultFrame r;
  r.index = t;
  Colours c;
  c.count.assign(source_.count.size(), 0);
  add_colours(c, result, mask);
  for (size_t i = 0; i < c.count.size(); ++i)
    if (c.count[i] > 0) r.bins.emplace_back(static_cast<uint32_t>(i), static_cast<uint32_t>(c.count[i]));
  r.uncovered = count_uncovered(result, target.image, hole_zone(mask, target.landmarks));
  r.seam = seam_visibility(result, target.image, zone);
  if (net_ && target.landmarks && o_.identity_stride > 0 && t % o_.identity_stride == 0)
    r.descriptor = net_->describe(result, *target.landmarks);
  results_.push_back(std::move(r));
}

cv::Mat QualityMeter::draw(const cv::Mat& result, const FaceFrame& target) const {
  cv::Mat out = result.clone();
  if (target.mask.empty()) return out;
  const cv::Mat zone = face_zone(target.mask, target.landmarks);
  std::vector<std::vector<cv::Point>> c;
  cv::findContours(zone.clone(), c, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::drawContours(out, c, -1, cv::Scalar(255, 0, 0), 1);  // face zone: blue
  c.clear();
  cv::findContours(target.mask.clone(), c, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::drawContours(out, c, -1, cv::Scalar(0, 255, 0), 1);  // face mask: green
  cv::Mat step;
  seam_visibility(result, target.image, zone, &step);
  std::vector<uint8_t> known = present(target_);
  if (source_.pixels > 0) {
    const std::vector<uint8_t> s = present(source_);
    for (size_t i = 0; i < known.size(); ++i) known[i] |= s[i];
  }
  cv::Mat lab, luma;
  prepare_lab_tables();
  cv::cvtColor(result, lab, cv::COLOR_BGR2Lab);
  cv::cvtColor(target.image, luma, cv::COLOR_BGR2GRAY);
  const int b = o_.colour_bins;
  const cv::Mat holes = hole_zone(target.mask, target.landmarks);
  for (int y = 0; y < out.rows; ++y) {
    const auto* r = result.ptr<cv::Vec3b>(y);
    const auto* p = lab.ptr<cv::Vec3b>(y);
    const uint8_t* m = target.mask.ptr<uint8_t>(y);
    const uint8_t* l = luma.ptr<uint8_t>(y);
    const uint8_t* h = holes.ptr<uint8_t>(y);
    const float* st = step.ptr<float>(y);
    auto* o = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < out.cols; ++x) {
      // seam edge: black (no step) to red (≥ 50 levels)
      if (st[x] > 0) o[x] = cv::Vec3b(0, 0, static_cast<uint8_t>(std::min(255.0f, 55 + 4 * st[x])));
      if (!m[x]) continue;
      const int i = ((p[x][0] * b >> 8) * b + (p[x][1] * b >> 8)) * b + (p[x][2] * b >> 8);
      if (!known[static_cast<size_t>(i)]) o[x] = cv::Vec3b(255, 0, 255);  // artefact: magenta
      if (h[x] && r[x][0] <= 8 && r[x][1] <= 8 && r[x][2] <= 8 && l[x] >= 40) o[x] = cv::Vec3b(255, 255, 0);  // uncovered: cyan
    }
  }
  return out;
}

QualityReport QualityMeter::finish() const {
  QualityReport q;
  q.frames = frames_;
  q.face_frames = face_frames_;
  q.source_colours = source_.pixels > 0;

  // Identity.
  if (!net_) {
    q.identity_note = "no face descriptor network";
  } else if (source_refs_.empty()) {
    q.identity_note = "no source reference face";
  } else if (target_refs_.empty()) {
    q.identity_note = "no target reference face";
  } else {
    const FaceDescriptor s = mean_descriptor(source_refs_), tg = mean_descriptor(target_refs_);
    q.reference_distance = descriptor_distance(s, tg);
    double ds = 0, dt = 0, nearer = 0, margin = std::numeric_limits<double>::infinity();
    for (const ResultFrame& r : results_) {
      if (!r.descriptor) continue;
      const double a = descriptor_distance(*r.descriptor, s), b = descriptor_distance(*r.descriptor, tg);
      ds += a, dt += b, nearer += a < b;
      if (b - a < margin) margin = b - a, q.identity_worst_frame = r.index;
      ++q.identity_frames;
    }
    if (q.identity_frames == 0) {
      q.identity_note = "no result frame with a tracked target face was described";
    } else {
      const double n = static_cast<double>(q.identity_frames);
      q.identity = true;
      q.distance_to_source = ds / n, q.distance_to_target = dt / n;
      q.nearer_source_fraction = nearer / n;
      q.min_margin = margin;
    }
  }

  // Artefacts, uncovered, seam.
  std::vector<uint8_t> known = present(target_);
  if (q.source_colours) {
    const std::vector<uint8_t> s = present(source_);
    for (size_t i = 0; i < known.size(); ++i) known[i] |= s[i];
  }
  double seam_sum = 0;
  for (const ResultFrame& r : results_) {
    int64_t a = 0;
    for (const auto& [bin, n] : r.bins)
      if (!known[bin]) a += n;
    q.artefacts_total += a;
    if (a > q.artefacts_max || q.artefacts_worst_frame < 0) q.artefacts_max = a, q.artefacts_worst_frame = r.index;
    q.uncovered_total += r.uncovered;
    if (r.uncovered > q.uncovered_max || q.uncovered_worst_frame < 0)
      q.uncovered_max = r.uncovered, q.uncovered_worst_frame = r.index;
    seam_sum += r.seam;
    if (!(r.seam <= q.seam_visibility_max)) q.seam_visibility_max = r.seam, q.seam_worst_frame = r.index;
  }
  if (face_frames_ > 0) {
    const double n = static_cast<double>(face_frames_);
    q.artefacts_per_frame = static_cast<double>(q.artefacts_total) / n;
    q.uncovered_per_frame = static_cast<double>(q.uncovered_total) / n;
    q.seam_visibility = seam_sum / n;
    q.psnr_face = psnr_face_sum_ / n;
  }

  // Flicker and background.
  if (o_.flicker && flicker_.frames() >= 2) {
    try {
      q.flicker = flicker_.flicker();
      q.flicker_worst_frame = flicker_.worst_frame();
    } catch (const Error&) {
      // A perfectly still target has no flicker scale: NaN.
    }
  }
  if (bg_n_ > 0) {
    q.psnr_background = bg_sq_ == 0 ? kPsnrCap : std::min(kPsnrCap, 10 * std::log10(255.0 * 255.0 / (bg_sq_ / bg_n_)));
    q.psnr_background_min = bg_min_;
    q.psnr_background_worst_frame = bg_worst_;
  }
  return q;
}

nlohmann::json to_json(const QualityReport& r) {
  nlohmann::json id = {{"available", r.identity}, {"frames", r.identity_frames}};
  if (r.identity) {
    id["distance_to_source"] = num(r.distance_to_source);
    id["distance_to_target"] = num(r.distance_to_target);
    id["nearer_source_fraction"] = num(r.nearer_source_fraction);
    id["min_margin"] = num(r.min_margin);
    id["worst_frame"] = r.identity_worst_frame;
    id["reference_distance"] = num(r.reference_distance);
  } else {
    id["note"] = r.identity_note;
  }
  nlohmann::json out = {{"frames", r.frames},
          {"face_frames", r.face_frames},
          {"flicker", num(r.flicker)},
          {"flicker_worst_frame", r.flicker_worst_frame},
          {"psnr_face_vs_target", num(r.psnr_face)},
          {"identity", id},
          {"artefacts",
           {{"per_frame", r.artefacts_per_frame}, {"total", r.artefacts_total}, {"max", r.artefacts_max},
            {"worst_frame", r.artefacts_worst_frame}, {"source_colours", r.source_colours}}},
          {"uncovered",
           {{"per_frame", r.uncovered_per_frame}, {"total", r.uncovered_total}, {"max", r.uncovered_max},
            {"worst_frame", r.uncovered_worst_frame}}},
          {"seam_visibility",
           {{"mean", num(r.seam_visibility)}, {"max", num(r.seam_visibility_max)}, {"worst_frame", r.seam_worst_frame}}},
          {"psnr_background",
           {{"pooled", num(r.psnr_background)}, {"min", num(r.psnr_background_min)},
            {"worst_frame", r.psnr_background_worst_frame}}}};
  const ParseFigures& p = r.parse;
  out["parse"] = {{"available", p.available}};
  if (!p.available) {
    out["parse"]["note"] = p.note;
    return out;
  }
  out["parse"]["frames"] = p.per_frame.size();
  out["source_hair"] = {{"mean_fraction", num(p.source_hair.mean)}, {"max_fraction", num(p.source_hair.worst)},
                        {"max_px", p.source_hair_max_px}, {"worst_frame", p.source_hair.worst_frame},
                        {"faulty_frames", p.source_hair.faulty_frames}};
  out["occluders_kept"] = {{"target_glasses", p.target_glasses}, {"frames", p.occluder_kept.frames},
                           {"mean", num(p.occluder_kept.mean)}, {"worst_side_min", num(p.occluder_worst_side.worst)},
                           {"worst_frame", p.occluder_worst_side.worst_frame},
                           {"faulty_frames", p.occluder_worst_side.faulty_frames}};
  out["brows"] = {{"source_contrast", num(p.source_brows)},
                  {"presence_mean", num(p.brow_presence.mean)}, {"presence_min", num(p.brow_presence.worst)},
                  {"missing_worst_frame", p.brow_presence.worst_frame}, {"missing_frames", p.brow_presence.faulty_frames},
                  {"target_showing_mean", num(p.brows_showing.mean)}, {"target_showing_max", num(p.brows_showing.worst)},
                  {"showing_worst_frame", p.brows_showing.worst_frame}, {"doubled_frames", p.brows_showing.faulty_frames}};
  out["specks"] = {{"per_frame", num(p.specks.mean)}, {"total", p.specks_total}, {"max", num(p.specks.worst)},
                   {"worst_frame", p.specks.worst_frame}, {"faulty_frames", p.specks.faulty_frames}};
  out["target_inside"] = {{"mean_fraction", num(p.target_inside.mean)}, {"max_fraction", num(p.target_inside.worst)},
                          {"worst_frame", p.target_inside.worst_frame}, {"faulty_frames", p.target_inside.faulty_frames}};
  out["skin_cast"] = {{"mean", num(p.skin_cast.mean)}, {"max", num(p.skin_cast.worst)},
                      {"worst_frame", p.skin_cast.worst_frame}, {"faulty_frames", p.skin_cast.faulty_frames}};
  return out;
}

}  // namespace facebooth
