// What the composite asks of a parse (parse.h): which of the source stays
// out, which of the target stays in front of the new face.
#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"
#include "pipeline/parse/parse.h"

namespace facebooth {

EyeLine eye_line(const Topology& topology, const Eigen::Matrix2Xf& xy) {
  auto centre = [&](int first) {
    cv::Point2f c(0, 0);
    for (int l = first; l < first + 6; ++l) {
      const auto v = static_cast<Eigen::Index>(topology.landmarks[static_cast<size_t>(l)]);
      c += cv::Point2f(xy(0, v), xy(1, v)) * (1.0f / 6.0f);
    }
    return c;
  };
  EyeLine e;
  const cv::Point2f r = centre(36), l = centre(42);
  e.point = (r + l) * 0.5f;
  const cv::Point2f across = l - r;
  const float n = std::max(1e-3f, std::hypot(across.x, across.y));
  e.up = cv::Point2f(across.y, -across.x) * (1.0f / n);  // image y grows down: up is the across vector turned left
  if (e.up.y > 0) e.up = -e.up;
  return e;
}

cv::Mat foreign_mask(const FaceParse& parse, const EyeLine& eyes) {
  return foreign_mask(parse, eyes, hanging_strands(parse, eyes));
}

cv::Mat foreign_mask(const FaceParse& parse, const EyeLine& eyes, const cv::Mat& strands) {
  const cv::Mat hair = part_mask(parse, [](FacePart p) { return p == FacePart::Hair; });
  cv::Mat out = part_mask(parse, [](FacePart p) { return p == FacePart::Occluder; });
  const cv::Rect box = cv::boundingRect(hair);
  for (int y = box.y; y < box.y + box.height; ++y) {
    const uint8_t* h = hair.ptr<uint8_t>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = box.x; x < box.x + box.width; ++x)
      if (h[x] && eyes.above(cv::Point2f(static_cast<float>(x), static_cast<float>(y)))) o[x] = 255;
  }
  if (!strands.empty()) out |= strands;
  return out;
}

cv::Mat hanging_strands(const FaceParse& parse, const EyeLine& eyes) {
  const cv::Mat hair = part_mask(parse, [](FacePart p) { return p == FacePart::Hair; });
  cv::Mat out = cv::Mat::zeros(hair.size(), CV_8U);
  const cv::Rect box = cv::boundingRect(hair);
  if (box.area() == 0) return out;
  // What of the hair below the eye line is left after an opening
  // kStrandWidth eye distances wide, in the pieces that reach up to the line
  // (within kStrandReach). A dark rim along the aligned face's edge or a
  // misread shadow is thinner, or lies lower, alone. On a grid f px a cell
  // (the parse's own canvas is coarser still): at 1080p a full-size opening
  // and labelling cost 15 ms a call.
  const double r = 0.5 * kStrandWidth * parse.iod_px;
  if (r < 1) return out;
  const int f = std::max(1, static_cast<int>(r / 2));
  const cv::Rect grid(box.x, box.y, (box.width + f - 1) / f * f, (box.height + f - 1) / f * f);
  cv::Mat padded = cv::Mat::zeros(grid.size(), CV_8U);
  const cv::Rect inside = grid & cv::Rect(0, 0, hair.cols, hair.rows);
  hair(inside).copyTo(padded(inside - grid.tl()));
  cv::Mat small, pieces, any_hair;
  cv::resize(padded, small, cv::Size(grid.width / f, grid.height / f), 0, 0, cv::INTER_AREA);
  any_hair = small > 0;
  small = small >= 128;
  const int rs = std::max(1, static_cast<int>(std::lround(r / f)));
  cv::morphologyEx(small, small, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, {2 * rs + 1, 2 * rs + 1}),
                   cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  auto centre = [&](int x, int y) {  // a cell's centre in the frame
    return cv::Point2f(static_cast<float>(grid.x + (x + 0.5) * f), static_cast<float>(grid.y + (y + 0.5) * f));
  };
  for (int y = 0; y < small.rows; ++y) {  // below the line only
    uint8_t* o = small.ptr<uint8_t>(y);
    for (int x = 0; x < small.cols; ++x)
      if (o[x] && eyes.above(centre(x, y))) o[x] = 0;
  }
  const int n = cv::connectedComponents(small, pieces, 8, CV_32S);
  if (n <= 1) return out;
  const float reach = static_cast<float>(kStrandReach * parse.iod_px);
  std::vector<uint8_t> hangs(static_cast<size_t>(n), 0);
  for (int y = 0; y < small.rows; ++y) {
    const int32_t* c = pieces.ptr<int32_t>(y);
    for (int x = 0; x < small.cols; ++x)
      if (c[x] > 0 && (eyes.point - centre(x, y)).dot(eyes.up) <= reach) hangs[static_cast<size_t>(c[x])] = 1;
  }
  for (int y = 0; y < small.rows; ++y) {
    const int32_t* c = pieces.ptr<int32_t>(y);
    uint8_t* o = small.ptr<uint8_t>(y);
    for (int x = 0; x < small.cols; ++x) o[x] = c[x] > 0 && hangs[static_cast<size_t>(c[x])] ? 255 : 0;
  }
  // With the hair they run on into, up to kStrandTaper eye distances on:
  // a strand's tapering end is thinner than the opening, but the same strand.
  if (cv::countNonZero(small) == 0) return out;
  const int taper = static_cast<int>(std::ceil(kStrandTaper * parse.iod_px / f));
  for (int i = 0; i < taper; ++i) {
    cv::dilate(small, small, cv::Mat());
    small &= any_hair;
  }
  // Back at full size, grown a cell (the grid's edge cells were half hair),
  // only where the parse says hair, and below the line.
  if (f > 1) cv::dilate(small, small, cv::Mat());
  cv::Mat strands;
  cv::resize(small, strands, grid.size(), 0, 0, cv::INTER_NEAREST);
  cv::Mat part = out(inside);
  cv::bitwise_and(strands(inside - grid.tl()), hair(inside), part);
  for (int y = inside.y; y < inside.y + inside.height; ++y) {
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = inside.x; x < inside.x + inside.width; ++x)
      if (o[x] && eyes.above(cv::Point2f(static_cast<float>(x), static_cast<float>(y)))) o[x] = 0;
  }
  return out;
}

int64_t fill_strands(cv::Mat& image, const FaceParse& parse, cv::Mat& strands, const cv::Mat& coverage) {
  if (strands.empty() || image.size() != strands.size() || parse.iod_px <= 0) return 0;
  if (!coverage.empty() && coverage.size() != image.size()) throw Error("parse", "coverage does not match the frame");
  const double iod = parse.iod_px;
  // Only inside the face: along its outline the hair is the edge of the
  // face (the seam runs there), and painting it frame by frame made the
  // outline flicker.
  cv::Rect area = cv::boundingRect(strands);  // where strands to paint lie
  cv::Mat inside;                             // over `area`: the strands to paint
  if (coverage.empty()) {
    inside = strands(area);
  } else {
    area &= cv::boundingRect(coverage);
    if (area.area() == 0) return 0;
    const int in = std::max(1, static_cast<int>(std::lround(kStrandInside * iod)));
    const cv::Rect grown = cv::Rect(area.x - in, area.y - in, area.width + 2 * in, area.height + 2 * in) &
                           cv::Rect(0, 0, image.cols, image.rows);
    cv::Mat inner;
    cv::erode(coverage(grown), inner, cv::getStructuringElement(cv::MORPH_RECT, {2 * in + 1, 2 * in + 1}),
              cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    inside = strands(area) & inner(area - grown.tl());
  }
  const cv::Rect found = cv::boundingRect(inside);
  if (found.area() == 0) return 0;
  const cv::Rect core = found + area.tl();
  const int f = std::max(1, static_cast<int>(0.02 * iod));  // a cell, px
  const int margin = static_cast<int>(std::lround((kStrandDarkReach + 0.2) * iod));
  cv::Rect roi(core.x - margin, core.y - margin, core.width + 2 * margin, core.height + 2 * margin);
  roi &= cv::Rect(0, 0, image.cols, image.rows);
  roi.width = roi.width / f * f;
  roi.height = roi.height / f * f;
  if (roi.width < f || roi.height < f) return 0;
  const cv::Size cells(roi.width / f, roi.height / f);
  const cv::Mat labels = parse.labels(roi);
  const cv::Mat drawn = coverage.empty() ? cv::Mat(roi.size(), CV_8U, cv::Scalar(255)) : (coverage(roi) != 0);
  const cv::Mat skin = (labels == static_cast<uint8_t>(FacePart::Skin)) & drawn;
  // Never next to an eye, a brow or the lips: their lashes and edges stay
  // crisp (the labels come in the parse's coarse steps).
  cv::Mat features = (labels == static_cast<uint8_t>(FacePart::Eyes)) | (labels == static_cast<uint8_t>(FacePart::Brows)) |
                     (labels == static_cast<uint8_t>(FacePart::Lips)) | (labels == static_cast<uint8_t>(FacePart::Mouth));
  const int keep_off = std::max(1, static_cast<int>(std::lround(0.04 * iod)));
  cv::dilate(features, features, cv::getStructuringElement(cv::MORPH_RECT, {2 * keep_off + 1, 2 * keep_off + 1}));
  cv::Mat fill = cv::Mat::zeros(roi.size(), CV_8U);
  {
    const cv::Rect both = (area & roi);
    fill(both - roi.tl()) = inside(both - area.tl()) & ~features(both - roi.tl());
  }
  // The strand's edge: its pixels are hair and skin at once, and the parse
  // (coarser than the frame) reads them as skin up to a tenth of an eye
  // distance in. The skin darker than the skin around it (kStrandDark of a
  // local mean of the skin off the strands, σ 0.15 IOD), reached from the
  // strand within kStrandDarkReach across such skin, is the strand's too.
  cv::Mat grey;
  cv::cvtColor(image(roi), grey, cv::COLOR_BGR2GRAY);
  cv::Mat known = skin & ~fill;
  cv::Mat sum_small, weight_small, threshold;  // cell means of the known skin's grey and of its share
  cv::resize(grey & known, sum_small, cells, 0, 0, cv::INTER_AREA);
  cv::resize(known, weight_small, cells, 0, 0, cv::INTER_AREA);
  sum_small.convertTo(sum_small, CV_32F);
  weight_small.convertTo(weight_small, CV_32F, 1.0 / 255);
  const double sigma = 0.15 * iod / f;
  cv::GaussianBlur(sum_small, sum_small, cv::Size(), sigma);
  cv::GaussianBlur(weight_small, weight_small, cv::Size(), sigma);
  cv::Mat reference_small = sum_small / cv::max(weight_small, 1e-3) * kStrandDark;
  reference_small.setTo(0, weight_small < 0.05);  // no skin near: nothing reads as darker than it
  reference_small.convertTo(reference_small, CV_8U);
  cv::resize(reference_small, threshold, roi.size(), 0, 0, cv::INTER_LINEAR);
  cv::Mat dark = (grey < threshold) & skin & ~features;
  cv::Mat seed_small, pass_small, grown;
  cv::resize(fill, seed_small, cells, 0, 0, cv::INTER_AREA);
  cv::resize(dark, pass_small, cells, 0, 0, cv::INTER_AREA);
  seed_small = seed_small > 0;
  pass_small = pass_small > 0;
  grown = seed_small.clone();
  for (int i = 0, n = static_cast<int>(std::ceil(kStrandDarkReach * iod / f)); i < n; ++i) {
    cv::dilate(grown, grown, cv::Mat());
    grown &= pass_small | seed_small;
  }
  cv::resize(grown, grown, roi.size(), 0, 0, cv::INTER_NEAREST);
  fill |= grown & dark;
  // And a rim of kStrandEdge around it all, over skin and hair.
  const int edge = std::max(1, static_cast<int>(std::lround(kStrandEdge * iod)));
  cv::dilate(fill, fill, cv::getStructuringElement(cv::MORPH_RECT, {2 * edge + 1, 2 * edge + 1}));
  fill &= (skin | (labels == static_cast<uint8_t>(FacePart::Hair))) & drawn & ~features;
  const int64_t painted = cv::countNonZero(fill);
  if (painted == 0) return 0;
  // The colour from the skin off it all: Telea inpainting on the cells (the
  // fill is smooth skin: its detail is the cells'), a cell known only where
  // all of it is.
  known = skin & ~fill;
  cv::Mat small, small_known, holes, filled, up;
  cv::resize(image(roi), small, cells, 0, 0, cv::INTER_AREA);
  cv::resize(known, small_known, cells, 0, 0, cv::INTER_AREA);
  holes = small_known < 250;
  if (cv::countNonZero(holes) == static_cast<int>(holes.total())) return 0;  // no skin to paint from
  cv::inpaint(small, holes, filled, 3, cv::INPAINT_TELEA);
  cv::resize(filled, up, roi.size(), 0, 0, cv::INTER_LINEAR);
  // Faded in over a cell on either side of its edge (never over a feature).
  cv::Mat alpha;
  cv::dilate(fill, alpha, cv::getStructuringElement(cv::MORPH_RECT, {2 * f + 1, 2 * f + 1}));
  alpha.convertTo(alpha, CV_32F, 1.0 / 255);
  cv::blur(alpha, alpha, cv::Size(2 * f + 1, 2 * f + 1));
  cv::Mat out = image(roi);
  for (int y = 0; y < roi.height; ++y) {
    cv::Vec3b* o = out.ptr<cv::Vec3b>(y);
    const cv::Vec3b* u = up.ptr<cv::Vec3b>(y);
    const float* w = alpha.ptr<float>(y);
    const uint8_t* d = drawn.ptr<uint8_t>(y);
    const uint8_t* q = features.ptr<uint8_t>(y);
    const uint8_t* m = fill.ptr<uint8_t>(y);
    for (int x = 0; x < roi.width; ++x) {
      const float a = m[x] ? 1.0f : std::min(1.0f, w[x]);
      if (a <= 0 || !d[x] || (q[x] && !m[x])) continue;
      for (int ch = 0; ch < 3; ++ch) o[x][ch] = cv::saturate_cast<uint8_t>(a * u[x][ch] + (1 - a) * o[x][ch]);
    }
  }
  strands(roi).setTo(0, fill);  // what is left is still foreign
  return painted;
}

std::vector<uint8_t> foreign_vertices(const FaceParse& parse, const EyeLine& eyes, const cv::Mat& foreign,
                                      const Eigen::Matrix2Xf& xy) {
  const size_t k = static_cast<size_t>(xy.cols());
  if (parse.vertex_labels.size() != k) throw Error("parse", "vertex labels do not match the mesh");
  std::vector<uint8_t> out(k, 0);
  const cv::Rect frame(0, 0, foreign.cols, foreign.rows);
  for (size_t v = 0; v < k; ++v) {
    const FacePart part = static_cast<FacePart>(parse.vertex_labels[v]);
    const cv::Point2f at(xy(0, static_cast<Eigen::Index>(v)), xy(1, static_cast<Eigen::Index>(v)));
    if (part == FacePart::Occluder) {
      out[v] = 1;
    } else if (part == FacePart::Hair) {
      const cv::Point px(static_cast<int>(std::lround(at.x)), static_cast<int>(std::lround(at.y)));
      out[v] = eyes.above(at) || (frame.contains(px) && foreign.at<uint8_t>(px) != 0);
    }
  }
  return out;
}

cv::Mat smooth_outline(const cv::Mat& mask, double sigma_px, double level) {
  const cv::Rect box = cv::boundingRect(mask);
  if (box.area() == 0 || sigma_px <= 0) return mask.clone();
  const int reach = static_cast<int>(std::ceil(3 * sigma_px));
  const cv::Rect roi = cv::Rect(box.x - reach, box.y - reach, box.width + 2 * reach, box.height + 2 * reach) &
                       cv::Rect(0, 0, mask.cols, mask.rows);
  // A wide Gaussian on a mask shrunk by f (its pixels' coverage), then
  // enlarged bilinearly: the same outline within a fraction of a pixel, at
  // 1/f² of the cost (1080p: σ ≈ 8 px over a 700 px box, 5.5 ms a frame).
  const int f = std::max(1, static_cast<int>(sigma_px / 2.5));
  cv::Mat blurred;
  if (f == 1) {
    cv::GaussianBlur(mask(roi), blurred, cv::Size(2 * reach + 1, 2 * reach + 1), sigma_px, sigma_px, cv::BORDER_REPLICATE);
  } else {
    // Padded to whole multiples of f: INTER_AREA by a fractional factor
    // takes its slow path (1.27 against 0.47 ms for a 700 px box).
    cv::Mat padded, small, big;
    cv::copyMakeBorder(mask(roi), padded, 0, (roi.height + f - 1) / f * f - roi.height, 0,
                       (roi.width + f - 1) / f * f - roi.width, cv::BORDER_REPLICATE);
    cv::resize(padded, small, cv::Size(padded.cols / f, padded.rows / f), 0, 0, cv::INTER_AREA);
    const double s = sigma_px / f;
    const int r = static_cast<int>(std::ceil(3 * s));
    cv::GaussianBlur(small, small, cv::Size(2 * r + 1, 2 * r + 1), s, s, cv::BORDER_REPLICATE);
    cv::resize(small, big, padded.size(), 0, 0, cv::INTER_LINEAR);
    blurred = big(cv::Rect(0, 0, roi.width, roi.height));
  }
  cv::Mat out = cv::Mat::zeros(mask.size(), CV_8U), out_roi = out(roi);
  cv::threshold(blurred, out_roi, level * 255.0 - 0.5, 255, cv::THRESH_BINARY);
  return out;
}

bool stays_in_front(FacePart p) {
  return p == FacePart::Glasses || p == FacePart::Occluder || p == FacePart::Hair || p == FacePart::FacialHair;
}

cv::Mat labels_where(const cv::Mat& labels, bool (*which)(FacePart)) {
  cv::Mat lut(1, 256, CV_8U);
  for (int i = 0; i < 256; ++i) lut.at<uint8_t>(i) = i < kFacePartCount && which(static_cast<FacePart>(i)) ? 255 : 0;
  cv::Mat out;
  cv::LUT(labels, lut, out);
  return out;
}

cv::Mat part_mask(const FaceParse& parse, bool (*which)(FacePart)) { return labels_where(parse.labels, which); }

namespace {

bool is_glasses(FacePart p) { return p == FacePart::Glasses; }
bool is_brow(FacePart p) { return p == FacePart::Brows; }

// out = target · α + out · (1 − α) over `roi` (α: CV_8U of the roi's size, 255 = all target).
void blend_target_over(cv::Mat& out, const cv::Mat& target, const cv::Rect& roi, const cv::Mat& alpha) {
  for (int y = 0; y < roi.height; ++y) {
    const uint8_t* w = alpha.ptr<uint8_t>(y);
    const cv::Vec3b* t = target.ptr<cv::Vec3b>(roi.y + y) + roi.x;
    cv::Vec3b* o = out.ptr<cv::Vec3b>(roi.y + y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      if (!w[x]) continue;
      for (int c = 0; c < 3; ++c) o[x][c] = static_cast<uint8_t>((t[x][c] * w[x] + o[x][c] * (255 - w[x]) + 127) / 255);
    }
  }
}
bool is_front_area(FacePart p) { return p == FacePart::Occluder || p == FacePart::Hair; }

// How much of a pixel is a thin line (a rim, a lens edge): its lightness'
// distance from the 9×9 median around it, 6 levels nothing, 20 all of it.
// The parse's glasses label is a few pixels wider than the rims; the skin
// in that margin is the target's, and must not come back over the new face.
cv::Mat line_weight(const cv::Mat& bgr) {
  cv::Mat grey, median, diff, weight;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  cv::medianBlur(grey, median, 9);
  cv::absdiff(grey, median, diff);
  diff.convertTo(weight, CV_8U, 255.0 / 14.0, -6.0 * 255.0 / 14.0);
  return weight;
}

// The components of `parts` that touch the region's outer band (within 2 px of its edge).
cv::Mat reaching_in(const cv::Mat& parts, const cv::Mat& region) {
  cv::Mat inner, labels;
  cv::erode(region, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  const int n = cv::connectedComponents(parts, labels, 8, CV_32S);
  if (n <= 1) return parts;
  std::vector<uint8_t> keep(static_cast<size_t>(n), 0);
  for (int y = 0; y < parts.rows; ++y) {
    const int32_t* l = labels.ptr<int32_t>(y);
    const uint8_t* in = inner.ptr<uint8_t>(y);
    for (int x = 0; x < parts.cols; ++x)
      if (l[x] > 0 && !in[x]) keep[static_cast<size_t>(l[x])] = 1;
  }
  cv::Mat out = cv::Mat::zeros(parts.size(), CV_8U);
  for (int y = 0; y < parts.rows; ++y) {
    const int32_t* l = labels.ptr<int32_t>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < parts.cols; ++x) o[x] = keep[static_cast<size_t>(l[x])] ? 255 : 0;
  }
  return out;
}

// Within kEyeReach IOD of a parse's Eyes pixels (CV_8U of the labels' size;
// the dilation over the eyes' box only).
constexpr double kEyeReach = 0.12;
cv::Mat near_eyes(const cv::Mat& labels, double iod_px) {
  cv::Mat eyes = labels_where(labels, [](FacePart p) { return p == FacePart::Eyes; });
  cv::Mat out = cv::Mat::zeros(labels.size(), CV_8U);
  const int r = std::max(1, static_cast<int>(std::lround(kEyeReach * iod_px)));
  const cv::Rect e = cv::boundingRect(eyes);
  if (e.area() == 0) return out;
  const cv::Rect box = cv::Rect(e.x - r, e.y - r, e.width + 2 * r, e.height + 2 * r) & cv::Rect(0, 0, labels.cols, labels.rows);
  cv::Mat grown_box = out(box);
  cv::dilate(eyes(box), grown_box, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * r + 1, 2 * r + 1}));
  return out;
}

}  // namespace

cv::Mat brow_guard(const Topology& topology, const Eigen::Matrix2Xf& xy, double iod_px, cv::Size size,
                   const FaceParse* parse) {
  cv::Mat guard = cv::Mat::zeros(size, CV_8U);
  if (parse && parse->valid && parse->labels.size() == size) {
    // The parse's brows, grown 0.05 IOD: its band follows a raised brow and
    // ends at the brow's outer points, so the hair over a temple beside a
    // brow's tail is not guarded.
    guard = labels_where(parse->labels, is_brow);
    const int r = std::max(1, static_cast<int>(std::lround(0.05 * iod_px)));
    // Grown over the parsed box only (its labels are Background outside it;
    // a sub-matrix's dilation reads past its edge from the whole frame).
    const cv::Rect box = cv::Rect(parse->box.x - r, parse->box.y - r, parse->box.width + 2 * r,
                                  parse->box.height + 2 * r) & cv::Rect(0, 0, size.width, size.height);
    if (box.area() == 0) return guard;
    cv::Mat grown, part = guard(box);
    cv::dilate(part, grown, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * r + 1, 2 * r + 1}));
    grown.copyTo(part);
    return guard;
  }
  const int thickness = std::max(3, static_cast<int>(std::lround(0.2 * iod_px)));
  const float lift = static_cast<float>(0.05 * iod_px);
  for (int first : {17, 22}) {
    std::vector<cv::Point> line;
    for (int l = first; l < first + 5; ++l) {
      const auto v = static_cast<Eigen::Index>(topology.landmarks[static_cast<size_t>(l)]);
      line.emplace_back(cvRound(xy(0, v)), cvRound(xy(1, v) - lift));
    }
    cv::polylines(guard, line, false, cv::Scalar(255), thickness, cv::LINE_8);
  }
  return guard;
}

cv::Mat rim_labels(const FaceParse& parse, const cv::Mat& target) {
  cv::Mat labels = parse.labels.clone();
  const cv::Mat glasses = part_mask(parse, is_glasses);
  const cv::Rect box = cv::boundingRect(glasses);
  if (box.area() == 0) return labels;
  const cv::Mat weak = glasses(box) & (line_weight(target(box)) < 128);
  labels(box).setTo(static_cast<uint8_t>(FacePart::Skin), weak);
  return labels;
}

int64_t overlay_target_front(cv::Mat& out, const cv::Mat& target, const cv::Mat& region, const FaceParse& parse) {
  // All of it inside the parsed neighbourhood (labels are Background outside it).
  const cv::Rect roi = cv::Rect(parse.box.x - 8, parse.box.y - 8, parse.box.width + 16, parse.box.height + 16) &
                       cv::Rect(0, 0, out.cols, out.rows);
  if (roi.area() == 0) return 0;
  const cv::Mat labels = parse.labels(roi), in_region = region(roi);
  cv::Mat glasses = labels_where(labels, is_glasses) & in_region;
  cv::Mat area = labels_where(labels, is_front_area) & in_region;
  // Beside the target's own eyes a dark liner's wing or the lashes' corner
  // reads as the hair next to them: hair there does not come back over the
  // new eyes (a hand does).
  area.setTo(0, near_eyes(labels, parse.iod_px) & labels_where(labels, [](FacePart p) { return p == FacePart::Hair; }));
  // A hand or a strand over the face is an area reaching in from outside the
  // region: specks of it, and islands inside the face (a dark patch of a
  // brow read as hair), are the parse's noise.
  cv::morphologyEx(area, area, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  area = reaching_in(area, in_region);
  // The labels come in the canvas' steps: a hair's edge down the new face's
  // side would show them as a staircase. At level ½ a straight edge stays
  // where it is (at 0.35 the hair grew over the new face: d13 → lwbsza's
  // distance to the source 0.496 → 0.507).
  if (parse.iod_px > 0) area = smooth_outline(area, 0.03 * parse.iod_px, 0.5) & in_region;
  const int64_t n = cv::countNonZero(glasses) + cv::countNonZero(area);
  if (n == 0) return 0;
  // A pixel's grow and a 3×3 soften: a rim's anti-aliased edge comes back
  // with it, and the new skin meets it without a step.
  cv::Mat g, a;
  cv::dilate(area, a, cv::Mat());
  cv::Mat alpha = a;
  if (cv::countNonZero(glasses) > 0) {  // (no rim: min(0, its weight) is 0, and the weight's median is not needed)
    cv::dilate(glasses, g, cv::Mat());
    alpha = cv::max(cv::min(g, line_weight(target(roi))), a);
  }
  cv::GaussianBlur(alpha, alpha, {3, 3}, 0);
  blend_target_over(out, target, roi, alpha);
  return n;
}

int64_t overlay_target_beard(cv::Mat& out, const cv::Mat& target, const cv::Mat& region, const FaceParse& parse,
                             const Topology& topology, const Eigen::Matrix2Xf& xy) {
  if (!parse.valid || parse.box.area() == 0 || parse.iod_px <= 0) return 0;
  const cv::Rect roi = parse.box & cv::Rect(0, 0, out.cols, out.rows);
  if (roi.area() == 0) return 0;
  cv::Mat beard = labels_where(parse.labels(roi), [](FacePart p) { return p == FacePart::FacialHair; }) & region(roi);
  if (cv::countNonZero(beard) == 0) return 0;
  // Not over the new face's lips and open mouth (the source's, where it
  // was aligned): a moustache stays above them, a goatee below.
  cv::Mat lips = cv::Mat::zeros(roi.size(), CV_8U);
  std::vector<cv::Point> outer;
  for (int l = 48; l < 60; ++l) {
    const auto v = static_cast<Eigen::Index>(topology.landmarks[static_cast<size_t>(l)]);
    outer.emplace_back(cvRound(xy(0, v)) - roi.x, cvRound(xy(1, v)) - roi.y);
  }
  cv::fillPoly(lips, std::vector<std::vector<cv::Point>>{outer}, 255);
  const int grow = std::max(1, static_cast<int>(std::lround(0.04 * parse.iod_px)));
  cv::dilate(lips, lips, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * grow + 1, 2 * grow + 1}));
  beard &= ~lips;
  // Stubble's specks are the parse's noise; a beard is an area.
  cv::morphologyEx(beard, beard, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
  const int64_t n = cv::countNonZero(beard);
  if (n == 0) return 0;
  // A beard's edge is soft: it fades into the new skin over ~0.03 IOD.
  cv::Mat alpha;
  const double sigma = std::max(0.8, 0.03 * parse.iod_px);
  cv::GaussianBlur(beard, alpha, cv::Size(), sigma);
  alpha = cv::min(alpha, region(roi));
  blend_target_over(out, target, roi, alpha);
  return n;
}

BrowSides brow_sides(const Topology& topology, const Eigen::Matrix2Xf& xy, const std::array<bool, 2>& source_under_hair) {
  auto at = [&](int l) {
    const auto v = static_cast<Eigen::Index>(topology.landmarks[static_cast<size_t>(l)]);
    return cv::Point2f(xy(0, v), xy(1, v));
  };
  BrowSides s;
  s.mid = (at(21) + at(22)) * 0.5f;
  s.across = at(22) - at(21);
  s.source_under_hair = source_under_hair;
  return s;
}

namespace {

// The brow pixels (CV_8U, of `roi`'s size) whose component lies on a side
// where the source's brow is under its fringe (`want` true) or not (false).
cv::Mat brows_on_sides(const cv::Mat& brows, const cv::Rect& roi, const BrowSides& sides, bool want) {
  cv::Mat comp, stats, centroids;
  const int n = cv::connectedComponentsWithStats(brows, comp, stats, centroids, 8, CV_32S);
  std::vector<uint8_t> keep(static_cast<size_t>(n), 0);
  for (int k = 1; k < n; ++k) {
    const cv::Point2f c(static_cast<float>(centroids.at<double>(k, 0)) + static_cast<float>(roi.x),
                        static_cast<float>(centroids.at<double>(k, 1)) + static_cast<float>(roi.y));
    keep[static_cast<size_t>(k)] = sides.source_under_hair[static_cast<size_t>(sides.side(c))] == want ? 255 : 0;
  }
  cv::Mat out = cv::Mat::zeros(brows.size(), CV_8U);
  for (int y = 0; y < brows.rows; ++y) {
    const int32_t* l = comp.ptr<int32_t>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < brows.cols; ++x) o[x] = keep[static_cast<size_t>(l[x])];
  }
  return out;
}

}  // namespace

int64_t overlay_target_brows(cv::Mat& out, const cv::Mat& target, const cv::Mat& region, const FaceParse& parse,
                             const BrowSides& sides) {
  if (!parse.valid || parse.box.area() == 0 || !sides.any()) return 0;
  const cv::Rect roi = parse.box & cv::Rect(0, 0, out.cols, out.rows);
  if (roi.area() == 0) return 0;
  cv::Mat brows = labels_where(parse.labels(roi), is_brow);
  cv::morphologyEx(brows, brows, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
  brows = brows_on_sides(brows, roi, sides, true) & region(roi);
  const int64_t n = cv::countNonZero(brows);
  if (n == 0) return 0;
  cv::Mat alpha;
  cv::dilate(brows, alpha, cv::Mat());
  cv::GaussianBlur(alpha, alpha, {3, 3}, 0);
  blend_target_over(out, target, roi, alpha);
  return n;
}

namespace {

int rings_of(const cv::Mat& target, float feather_px) {
  return feather_px > 0 && !target.empty() ? static_cast<int>(std::ceil(feather_px)) : 0;
}

// The region's pixels the new face covers whole (CV_8U of `roi`'s size):
// where blend_frame()'s feather α is 1, past every ring of feather_steps()
// (0 outside `box`, a rectangle of roi). Without the target or a feather:
// the region.
cv::Mat opaque_part(const cv::Mat& region, const cv::Rect& roi, const cv::Rect& box, const cv::Mat& target,
                    float feather_px) {
  const int rings = rings_of(target, feather_px);
  if (rings <= 0) return region(roi);
  cv::Mat opaque(roi.size(), CV_8U, cv::Scalar(0));  // a buffer of its own: `= zeros()` would write into the region
  cv::Mat opaque_box = opaque(box);
  cv::compare(feather_steps(region, box + roi.tl(), feather_px), rings, opaque_box, cv::CMP_GT);
  return opaque;
}

// `mask` (CV_8U of `roi`'s size, never on `opaque`) painted over in out(roi)
// from what lies around it (Telea): the new face inside, the target's skin
// outside. Outside the frame-sized `region` the painted pixels are the
// result. Under the feather's ramp the result is α·face + (1 − α)·target:
// the target's share goes to the painted pixels, out + (1 − α)·(painted −
// target), and the source's own pixels there keep their α — blend_frame()'s
// α, from feather_steps(). Without the target or a feather, the painted
// pixels replace the mask's.
void paint_over(cv::Mat& out, const cv::Mat& target, const cv::Mat& region, const cv::Rect& roi, const cv::Mat& mask,
                float feather_px) {
  const cv::Rect box = cv::boundingRect(mask);
  if (box.area() == 0) return;
  const cv::Rect pad = cv::Rect(box.x - 6, box.y - 6, box.width + 12, box.height + 12) & cv::Rect(0, 0, roi.width, roi.height);
  cv::Mat patch = out(roi)(pad), filled;
  const cv::Mat m = mask(pad);
  cv::inpaint(patch, m, filled, 3, cv::INPAINT_TELEA);
  if (feather_px <= 0 || target.empty()) {
    filled.copyTo(patch, m);
    return;
  }
  const cv::Mat before = target(roi)(pad);
  const cv::Mat steps = feather_steps(region, pad + roi.tl(), feather_px);
  for (int y = 0; y < patch.rows; ++y) {
    const uint8_t* w = m.ptr<uint8_t>(y);
    const uint8_t* d = steps.ptr<uint8_t>(y);
    const cv::Vec3b* t = before.ptr<cv::Vec3b>(y);
    const cv::Vec3b* f = filled.ptr<cv::Vec3b>(y);
    cv::Vec3b* o = patch.ptr<cv::Vec3b>(y);
    for (int x = 0; x < patch.cols; ++x) {
      if (!w[x]) continue;
      const float share = 1.0f - feather_alpha(d[x], feather_px);  // the target's
      for (int c = 0; c < 3; ++c)
        o[x][c] = cv::saturate_cast<uint8_t>(static_cast<float>(o[x][c]) + share * (static_cast<float>(f[x][c]) - static_cast<float>(t[x][c])));
    }
  }
}

// The parse's box grown by `reach` px, within the frame.
cv::Rect grown_box(const FaceParse& parse, int reach, cv::Size frame) {
  return cv::Rect(parse.box.x - reach, parse.box.y - reach, parse.box.width + 2 * reach, parse.box.height + 2 * reach) &
         cv::Rect(0, 0, frame.width, frame.height);
}

}  // namespace

int64_t erase_target_brows(cv::Mat& out, const cv::Mat& region, const FaceParse& parse, const BrowSides* sides,
                           const cv::Mat& target, float feather_px) {
  if (!parse.valid || parse.box.area() == 0) return 0;
  const int reach = std::max(2, static_cast<int>(std::lround(0.3 * parse.iod_px)));
  const cv::Rect roi = grown_box(parse, reach, out.size());
  if (roi.area() == 0) return 0;
  const cv::Mat in_region = region(roi);
  if (cv::countNonZero(in_region) == 0) return 0;
  cv::Mat brows = labels_where(parse.labels(roi), is_brow);
  const cv::Rect labelled = cv::boundingRect(brows);
  if (labelled.area() == 0) return 0;
  // A brow under the feather's ramp shows as a dark smudge inside the seam.
  const cv::Mat opaque = opaque_part(region, roi, labelled, target, feather_px);
  brows &= ~opaque;
  // The region grown by `reach` only over the brow labels' box: a dilation
  // of a sub-matrix reads its neighbours past the box from the whole frame,
  // so these are the whole box's pixels (0.3 IOD a side over the whole box
  // took half a 1080p replay).
  const cv::Rect candidates = cv::boundingRect(brows);
  if (candidates.area() == 0) return 0;
  cv::Mat near = cv::Mat::zeros(roi.size(), CV_8U), near_box = near(candidates);
  cv::dilate(in_region(candidates), near_box, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * reach + 1, 2 * reach + 1}));
  brows &= near;
  // Specks of a brow label are the parse's noise, not a brow showing.
  cv::morphologyEx(brows, brows, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
  if (sides && sides->any()) brows = brows_on_sides(brows, roi, *sides, false);
  const int64_t n = cv::countNonZero(brows);
  if (n == 0) return 0;
  cv::dilate(brows, brows, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  brows &= ~opaque;  // the new face is not repainted
  paint_over(out, target, region, roi, brows, feather_px);
  return n;
}

int64_t erase_target_eye_fringes(cv::Mat& out, const cv::Mat& region, const FaceParse& parse, const cv::Mat& target,
                                 float feather_px) {
  if (!parse.valid || parse.box.area() == 0) return 0;
  const cv::Rect roi = grown_box(parse, 2, out.size());
  if (roi.area() == 0) return 0;
  const cv::Mat in_region = region(roi);
  cv::Mat eyes = labels_where(parse.labels(roi), [](FacePart p) { return p == FacePart::Eyes; });
  const cv::Rect labelled = cv::boundingRect(eyes);
  if (labelled.area() == 0 || cv::countNonZero(in_region(labelled)) == 0) return 0;
  const cv::Mat opaque = opaque_part(region, roi, labelled, target, feather_px);
  // Only an eye the new face replaces (most of it under the opaque part)
  // loses what sticks out of it: a whole eye left beside the region (the far
  // eye of a turned head) is the face's eye.
  cv::Mat comp, stats, centroids;  // over the eyes' box: comp's (x, y) is roi's (labelled.x + x, labelled.y + y)
  const int k = cv::connectedComponentsWithStats(eyes(labelled), comp, stats, centroids, 8, CV_32S);
  std::vector<int> inside(static_cast<size_t>(k), 0);
  for (int y = 0; y < labelled.height; ++y) {
    const int32_t* l = comp.ptr<int32_t>(y);
    const uint8_t* o = opaque.ptr<uint8_t>(labelled.y + y) + labelled.x;
    for (int x = 0; x < labelled.width; ++x)
      if (l[x] > 0 && o[x]) ++inside[static_cast<size_t>(l[x])];
  }
  cv::Mat fringe = cv::Mat::zeros(roi.size(), CV_8U);
  for (int y = 0; y < labelled.height; ++y) {
    const int32_t* l = comp.ptr<int32_t>(y);
    const uint8_t* o = opaque.ptr<uint8_t>(labelled.y + y) + labelled.x;
    uint8_t* f = fringe.ptr<uint8_t>(labelled.y + y) + labelled.x;
    for (int x = 0; x < labelled.width; ++x)
      if (l[x] > 0 && !o[x] && 2 * inside[static_cast<size_t>(l[x])] >= stats.at<int32_t>(l[x], cv::CC_STAT_AREA)) f[x] = 255;
  }
  const int64_t n = cv::countNonZero(fringe);
  if (n == 0) return 0;
  cv::dilate(fringe, fringe, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  fringe &= ~opaque;
  paint_over(out, target, region, roi, fringe, feather_px);
  return n;
}

}  // namespace facebooth
