// ParseMeter (parse_figures.h): the parse figures over a stream of result
// frames, each target frame parsed in order by the target clip's parser.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/quality/parse_figures.h"

namespace facebooth {

namespace {

// Mean and worst of one figure over the frames; `low_is_bad`: the worst is the minimum.
FigureStat stat_of(const std::vector<ParseFigures::Frame>& frames, double ParseFigures::Frame::*field, bool low_is_bad,
                   double fault) {
  FigureStat s;
  double sum = 0;
  for (const auto& f : frames) {
    const double v = f.*field;
    if (!std::isfinite(v)) continue;
    sum += v, ++s.frames;
    if (s.worst_frame < 0 || (low_is_bad ? v < s.worst : v > s.worst)) s.worst = v, s.worst_frame = f.index;
    s.faulty_frames += low_is_bad ? v < fault : v > fault;
  }
  if (s.frames) s.mean = sum / static_cast<double>(s.frames);
  return s;
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

ParseMeter::ParseMeter(ParseModel source, ParseModel target, const Topology* topology, ParseOptions source_options,
                       ParseOptions target_options, bool draw)
    : source_parser_(std::move(source), topology, source_options),
      target_parser_(std::move(target), topology, target_options),
      draw_(draw) {}

void ParseMeter::add_source(const FaceInput& face) {
  if (!face.landmarks) throw Error("quality", "parse figures: a source face without landmarks");
  // Faces far apart in time: each on its own, no bonus from the one before.
  source_parser_.reset();
  const FaceParse p = source_parser_.parse(face);
  if (!p.valid) return;
  source_hair_.add(p.labels, p.box, *face.landmarks);
  const double b = brow_contrast(face.image, *face.landmarks, p.labels);
  if (std::isfinite(b)) source_brows_.push_back(b);
}

void ParseMeter::keep_drawing(const std::string& kind, int64_t index, const cv::Mat& result, const cv::Mat& marks,
                              const cv::Scalar& colour, const cv::Mat& region) {
  cv::Mat out = result.clone();
  std::vector<std::vector<cv::Point>> c;
  cv::findContours(region.clone(), c, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::drawContours(out, c, -1, cv::Scalar(0, 255, 0), 1);  // the face region: green
  if (!marks.empty()) {
    out.setTo(colour, marks);
    if (kind == "specks") {  // single pixels: ringed, to be found
      cv::Mat labels, stats, centroids;
      const int n = cv::connectedComponentsWithStats(marks, labels, stats, centroids, 8, CV_32S);
      for (int k = 1; k < n; ++k)
        cv::circle(out, {cvRound(centroids.at<double>(k, 0)), cvRound(centroids.at<double>(k, 1))}, 6, colour, 1);
    }
  }
  drawn_[kind] = {index, out};
}

void ParseMeter::add_result(int64_t index, const cv::Mat& result, const FaceInput& target, const cv::Mat& region) {
  if (!target.landmarks) throw Error("quality", "parse figures: a target face without landmarks");
  if (result.size() != target.image.size() || region.size() != result.size())
    throw Error("quality", "parse figures: the result, the target and the region are not of one size");
  if (std::isnan(source_brows_median_) && !source_brows_.empty()) {
    source_brows_median_ = median(source_brows_);
  }
  const FaceParse p = target_parser_.parse(target);
  if (!p.valid) return;
  // Everything on the face's box (the region and the brows above it, grown
  // by half an eye distance): the figures' masks and dilations cost by area.
  const cv::Rect box = cv::boundingRect(region) | cv::boundingRect(p.labels != 0);
  const int grow = cvRound(0.5 * std::max(p.iod_px, 8.0));
  const cv::Rect roi = cv::Rect(box.x - grow, box.y - grow, box.width + 2 * grow, box.height + 2 * grow) &
                       cv::Rect(0, 0, result.cols, result.rows);
  if (roi.empty()) return;
  const cv::Mat res = result(roi), tgt = target.image(roi), reg = region(roi), labels = p.labels(roi);
  std::array<cv::Point2f, 68> lm = *target.landmarks;
  for (auto& q : lm) q -= cv::Point2f(static_cast<float>(roi.x), static_cast<float>(roi.y));
  FaceParse rims = p;  // rim_labels reads the parse's labels and glasses on the box
  rims.labels = labels;
  ParseFigures::Frame f;
  f.index = index;
  cv::Mat hair_marks, kept_marks, showing_marks, speck_marks, inside_marks;
  cv::Mat* hm = draw_ ? &hair_marks : nullptr;
  cv::Mat* km = draw_ ? &kept_marks : nullptr;
  cv::Mat* sm = draw_ ? &showing_marks : nullptr;
  cv::Mat* pm = draw_ ? &speck_marks : nullptr;
  cv::Mat* im = draw_ ? &inside_marks : nullptr;

  const PartCount hair = source_hair_in_skin(res, tgt, labels, reg, lm, source_hair_, hm);
  f.source_hair = hair.fraction, f.source_hair_px = hair.pixels;

  const OccluderKept kept = occluder_kept(res, tgt, rim_labels(rims, tgt), reg, {FacePart::Glasses, FacePart::Occluder}, 24, km);
  // A few stray pixels the parse called an occluder are not judged.
  const double min_pixels = std::max<double>(ParseFigures::kMinOccluderPixels, 0.02 * p.iod_px * p.iod_px);
  if (static_cast<double>(kept.pixels) >= min_pixels) f.occluder_kept = kept.kept, f.occluder_worst_side = kept.worst_side;

  // Against the weaker of the source's usual brows and the target's in this
  // frame: where the target's own brows are faint (light, a turn) the
  // result's may be too.
  const double shown = brow_contrast(res, lm, labels), own = brow_contrast(tgt, lm, labels);
  // (A source whose brows lie under its fringe has none of its own to show:
  // then the target's.)
  const double expected = !std::isfinite(source_brows_median_) ? own
                          : std::isfinite(own)                 ? std::min(source_brows_median_, own)
                                                               : source_brows_median_;
  if (std::isfinite(shown) && expected >= 0.05) f.brow_presence = shown / expected;
  f.brows_showing = target_brows_showing(res, tgt, lm, labels, sm, source_parser_.model().brows_under_hair);

  const cv::Mat zone = speck_zone(labels, reg, lm, source_parser_.model().glasses);
  const Specks specks = count_specks(res, tgt, zone, source_parser_.model(), target_parser_.model(), 24, 16, pm);
  f.specks = specks.specks;
  f.target_inside = target_face_inside(res, tgt, zone, reg, lm, im).fraction;
  f.skin_cast = skin_cast(res, tgt, zone, source_parser_.model(), target_parser_.model());
  frames_.push_back(f);

  if (!draw_) return;
  auto worse = [&](const std::string& kind, double badness) {
    if (!std::isfinite(badness)) return false;
    auto it = drawn_value_.find(kind);
    if (it != drawn_value_.end() && !(badness > it->second)) return false;
    drawn_value_[kind] = badness;
    return true;
  };
  auto full = [&](const cv::Mat& m) {
    cv::Mat out = cv::Mat::zeros(result.size(), CV_8U);
    if (!m.empty()) m.copyTo(out(roi));
    return out;
  };
  // A figure with nothing to show (no hair, no speck) draws no frame.
  if (f.source_hair > 0 && worse("source_hair", f.source_hair)) keep_drawing("source_hair", index, result, full(hair_marks), {0, 128, 255}, region);
  if (worse("occluders", -f.occluder_worst_side)) keep_drawing("occluders", index, result, full(kept_marks), {0, 0, 255}, region);
  if (worse("brows_missing", -f.brow_presence)) keep_drawing("brows_missing", index, result, cv::Mat(), {0, 0, 0}, region);
  if (f.brows_showing > 0 && worse("brows_showing", f.brows_showing)) keep_drawing("brows_showing", index, result, full(showing_marks), {0, 255, 255}, region);
  if (f.specks > 0 && worse("specks", static_cast<double>(f.specks))) keep_drawing("specks", index, result, full(speck_marks), {255, 0, 255}, region);
  if (f.target_inside > 0 && worse("target_inside", f.target_inside)) keep_drawing("target_inside", index, result, full(inside_marks), {255, 255, 0}, region);
  if (worse("skin_cast", f.skin_cast)) keep_drawing("skin_cast", index, result, full(zone), {0, 255, 0}, region);
}

ParseFigures ParseMeter::finish() const {
  ParseFigures r;
  r.available = true;
  r.target_glasses = target_parser_.model().glasses;
  r.source_brows = source_brows_.empty() ? std::numeric_limits<double>::quiet_NaN() : median(source_brows_);
  r.per_frame = frames_;
  using F = ParseFigures::Frame;
  r.source_hair = stat_of(frames_, &F::source_hair, false, ParseFigures::kHairFault);
  for (const auto& f : frames_) r.source_hair_max_px = std::max(r.source_hair_max_px, f.source_hair_px);
  r.occluder_kept = stat_of(frames_, &F::occluder_kept, true, ParseFigures::kKeptFault);
  r.occluder_worst_side = stat_of(frames_, &F::occluder_worst_side, true, ParseFigures::kKeptFault);
  r.brow_presence = stat_of(frames_, &F::brow_presence, true, ParseFigures::kPresenceFault);
  r.brows_showing = stat_of(frames_, &F::brows_showing, false, ParseFigures::kShowingFault);
  r.target_inside = stat_of(frames_, &F::target_inside, false, ParseFigures::kInsideFault);
  r.skin_cast = stat_of(frames_, &F::skin_cast, false, ParseFigures::kCastFault);
  FigureStat s;
  double sum = 0;
  for (const auto& f : frames_) {
    sum += static_cast<double>(f.specks), ++s.frames, r.specks_total += f.specks;
    if (s.worst_frame < 0 || static_cast<double>(f.specks) > s.worst) s.worst = static_cast<double>(f.specks), s.worst_frame = f.index;
    s.faulty_frames += f.specks >= ParseFigures::kSpecksFault;
  }
  if (s.frames) s.mean = sum / static_cast<double>(s.frames);
  r.specks = s;
  return r;
}

}  // namespace facebooth
