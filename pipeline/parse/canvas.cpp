// The face-attached canvas (canvas.h): one similarity from the eye centres,
// a pyramid step per halving when the face is larger than the canvas, and
// the geometric zones drawn from the landmarks and the mesh.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/common/lab_tables.h"
#include "pipeline/parse/canvas.h"

namespace facebooth::parse_detail {

namespace {

cv::Point2f mean_of(const std::array<cv::Point2f, 68>& lm, int from, int to) {
  cv::Point2f s(0, 0);
  for (int i = from; i <= to; ++i) s += lm[static_cast<size_t>(i)];
  return s * (1.0f / static_cast<float>(to - from + 1));
}

cv::Point2f apply(const cv::Matx23d& m, const cv::Point2f& p) {
  return {static_cast<float>(m(0, 0) * p.x + m(0, 1) * p.y + m(0, 2)),
          static_cast<float>(m(1, 0) * p.x + m(1, 1) * p.y + m(1, 2))};
}

std::vector<cv::Point> poly(const std::array<cv::Point2f, 68>& lm, int from, int to) {
  std::vector<cv::Point> p;
  for (int i = from; i <= to; ++i) p.emplace_back(cvRound(lm[static_cast<size_t>(i)].x), cvRound(lm[static_cast<size_t>(i)].y));
  return p;
}

std::array<cv::Point2f, 68> input_landmarks(const FaceInput& face, const Topology* topology) {
  if (face.landmarks) return *face.landmarks;
  if (face.xy.cols() == 0) throw Error("parse", "neither landmarks nor a mesh were given");
  std::array<cv::Point2f, 68> lm{};
  for (size_t i = 0; i < 68; ++i) {
    const Eigen::Index v = topology->landmarks[i];
    lm[i] = {face.xy(0, v), face.xy(1, v)};
  }
  return lm;
}

void check(const FaceInput& face, const Topology* topology) {
  if (face.image.empty() || face.image.type() != CV_8UC3) throw Error("parse", "the frame is not 8-bit BGR");
  if (face.xy.cols() == 0) return;
  if (!topology) throw Error("parse", "a mesh was given without its topology");
  size_t k = 0;
  for (const auto& t : topology->triangles)
    for (int32_t v : t) k = std::max(k, static_cast<size_t>(v) + 1);
  if (static_cast<size_t>(face.xy.cols()) < k) throw Error("parse", "the mesh has fewer vertices than its topology");
  if (!face.visible.empty() && face.visible.size() != static_cast<size_t>(face.xy.cols()))
    throw Error("parse", "visible flags do not match the mesh's vertex count");
}

// The frame's face box resampled onto the canvas, pyramid-reduced first.
// The frame pixels the canvas is resampled from: its corners' bounding box,
// 4 px more (bilinear taps, the pyramid's), not clipped to the frame.
cv::Rect footprint(const cv::Matx23d& to_canvas, cv::Size size) {
  std::vector<cv::Point2f> corners;
  cv::Matx23d inv;
  cv::invertAffineTransform(to_canvas, inv);
  for (cv::Point2f q : {cv::Point2f(0, 0), cv::Point2f(static_cast<float>(size.width), 0),
                        cv::Point2f(0, static_cast<float>(size.height)),
                        cv::Point2f(static_cast<float>(size.width), static_cast<float>(size.height))})
    corners.push_back(apply(inv, q));
  cv::Rect roi = cv::boundingRect(corners);
  roi.x -= 4, roi.y -= 4, roi.width += 8, roi.height += 8;
  return roi;
}

// The frame → canvas similarity that puts the eye centres at (∓0.5, 0) IOD;
// the IOD in the frame in `iod_px`.
cv::Matx23d canvas_transform(const std::array<cv::Point2f, 68>& lm, double ppi, double& iod_px) {
  const cv::Point2f le = mean_of(lm, 36, 41), re = mean_of(lm, 42, 47);
  const cv::Point2f d = re - le;
  iod_px = std::hypot(d.x, d.y);
  if (!(iod_px >= 4)) throw Error("parse", "the eyes are less than 4 px apart");
  const double ex = d.x / iod_px, ey = d.y / iod_px, k = ppi / iod_px;
  const cv::Point2f o = (le + re) * 0.5f;
  // Rows: canvas x along the eye line, canvas y along its normal (down for an upright face).
  cv::Matx23d m(k * ex, k * ey, 0, -k * ey, k * ex, 0);
  m(0, 2) = -kU0 * ppi - (m(0, 0) * o.x + m(0, 1) * o.y);
  m(1, 2) = -kV0 * ppi - (m(1, 0) * o.x + m(1, 1) * o.y);
  return m;
}

cv::Size canvas_size(double ppi) {
  return {static_cast<int>(std::lround((kU1 - kU0) * ppi)), static_cast<int>(std::lround((kV1 - kV0) * ppi))};
}

void resample(Canvas& c, const cv::Mat& image) {
  cv::Rect roi = footprint(c.to_canvas, c.size) & cv::Rect(0, 0, image.cols, image.rows);
  c.bgr = cv::Mat::zeros(c.size, CV_8UC3);
  c.in_frame = cv::Mat::zeros(c.size, CV_8U);
  if (roi.empty()) return;
  cv::Mat src = image(roi);
  double scale = 1;
  while (c.iod_px / (2 * scale) >= 1.5 * c.ppi && src.cols > 8 && src.rows > 8) {
    cv::Mat half;
    cv::pyrDown(src, half);
    src = half;
    scale *= 2;
  }
  // canvas = A (scale · q + roi.tl) + b for a pixel q of the reduced box.
  cv::Matx23d m = c.to_canvas;
  m(0, 2) += m(0, 0) * roi.x + m(0, 1) * roi.y;
  m(1, 2) += m(1, 0) * roi.x + m(1, 1) * roi.y;
  for (int r = 0; r < 2; ++r) m(r, 0) *= scale, m(r, 1) *= scale;
  cv::warpAffine(src, c.bgr, m, c.size, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::Mat ones(src.size(), CV_8U, cv::Scalar(255));
  cv::warpAffine(ones, c.in_frame, m, c.size, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
  cv::erode(c.in_frame, c.in_frame, cv::Mat());
}

// Mean canvas Lab along a polyline drawn `thickness` wide, shifted up by
// `dy`, inside `roi` (which holds every shift tried); L < 0 when the line
// leaves the frame.
cv::Scalar line_lab(const Canvas& c, const cv::Rect& roi, const std::vector<cv::Point>& line, int dy, int thickness,
                    cv::Mat& scratch) {
  std::vector<cv::Point> l = line;
  for (auto& p : l) p -= cv::Point(roi.x, roi.y + dy);
  scratch.setTo(0);
  cv::polylines(scratch, l, false, 255, thickness);
  scratch &= c.in_frame(roi);
  if (cv::countNonZero(scratch) < 4) return cv::Scalar(-1, 0, 0);
  return cv::mean(c.lab(roi), scratch);
}

// How far (canvas pixels, ≥ 0) a brow's dark ridge lies above its landmark
// line: the upward shift, within 0.45 IOD, where the line is darkest against
// what lies 0.12 IOD above and below it, if that ridge is clearly darker
// (8 L levels) than the ridge at the landmarks. 0 when the brow is where its
// points say. (A fringe is no such ridge: a dark one is as dark above its
// edge, a grey one no darker than the skin.) O(the band's box) a shift.
int brow_lift(const Canvas& c, const std::vector<cv::Point>& line) {
  const int thick = std::max(1, c.len(0.06)), gap = c.len(0.12), reach = c.len(0.45);
  const cv::Rect roi = (cv::boundingRect(line) + cv::Size(2 * thick + 1, reach + 2 * gap + 2 * thick + 1) -
                        cv::Point(thick, reach + gap + thick)) & cv::Rect(0, 0, c.size.width, c.size.height);
  if (roi.area() == 0) return 0;
  cv::Mat scratch(roi.size(), CV_8U);
  auto ridge = [&](int dy) {
    const double mid = line_lab(c, roi, line, dy, thick, scratch)[0];
    const double up = line_lab(c, roi, line, dy + gap, thick, scratch)[0];
    const double down = line_lab(c, roi, line, dy - gap, thick, scratch)[0];
    if (mid < 0 || up < 0 || down < 0) return -1e9;
    return std::min(up, down) - mid;
  };
  const double at_points = ridge(0);
  int best = 0;
  double best_ridge = at_points;
  for (int dy = 1; dy <= reach; ++dy) {
    const double r = ridge(dy);
    if (r > best_ridge) best_ridge = r, best = dy;
  }
  return best_ridge >= at_points + 8 ? best : 0;
}

void draw_zones(Canvas& c, const Topology* topology) {
  const auto& lm = c.lm;
  c.face = cv::Mat::zeros(c.size, CV_8U);
  if (!c.vertices.empty()) {
    // Front-facing triangles keep the mesh's winding on the canvas; those of
    // the other sign are the far side of a turned head, folded over.
    auto area = [&](const std::array<int32_t, 3>& t) {
      const cv::Point2f a = c.vertices[static_cast<size_t>(t[0])], b = c.vertices[static_cast<size_t>(t[1])],
                        d = c.vertices[static_cast<size_t>(t[2])];
      return (b - a).cross(d - a);
    };
    double sum = 0;
    for (const auto& t : topology->triangles) sum += area(t);
    for (const auto& t : topology->triangles) {
      if (!c.visible.empty() && !(c.visible[static_cast<size_t>(t[0])] && c.visible[static_cast<size_t>(t[1])] &&
                                  c.visible[static_cast<size_t>(t[2])]))
        continue;
      if (area(t) * sum < 0) continue;
      const cv::Point p[3] = {c.vertices[static_cast<size_t>(t[0])], c.vertices[static_cast<size_t>(t[1])],
                              c.vertices[static_cast<size_t>(t[2])]};
      cv::fillConvexPoly(c.face, p, 3, 255);
    }
  } else {
    std::vector<cv::Point> outline = poly(lm, 0, 16);
    for (int i = 26; i >= 17; --i) {
      const cv::Point2f& p = lm[static_cast<size_t>(i)];
      outline.emplace_back(cvRound(p.x), cvRound(p.y - 0.5 * c.ppi));
    }
    cv::fillPoly(c.face, std::vector<std::vector<cv::Point>>{outline}, 255);
  }
  c.eyes = cv::Mat::zeros(c.size, CV_8U);
  c.lips = cv::Mat::zeros(c.size, CV_8U);
  c.mouth = cv::Mat::zeros(c.size, CV_8U);
  cv::fillPoly(c.eyes, std::vector<std::vector<cv::Point>>{poly(lm, 36, 41), poly(lm, 42, 47)}, 255);
  cv::fillPoly(c.lips, std::vector<std::vector<cv::Point>>{poly(lm, 48, 59)}, 255);
  cv::fillPoly(c.mouth, std::vector<std::vector<cv::Point>>{poly(lm, 60, 67)}, 255);
  c.lips.setTo(0, c.mouth);
  // Brows: dlib's points run along the brow's middle; the band is ±0.1 IOD
  // about them, a little more below (the brow's lower edge). A raised brow
  // sits above its points (the landmarks and the mesh lag it): the band
  // also covers the brow's dark ridge where brow_lift finds it higher.
  // Each band ends 0.05 IOD past the brow's outer points (the line's round
  // caps reached the hair over a temple, a strand then read as brow).
  c.brow_band = cv::Mat::zeros(c.size, CV_8U);
  for (int from : {17, 22}) {
    std::vector<cv::Point> line = poly(lm, from, from + 4);
    for (auto& p : line) p.y += c.len(0.03);
    cv::Mat band = cv::Mat::zeros(c.size, CV_8U);
    cv::polylines(band, line, false, 255, 2 * c.len(0.09) + 1);
    const int lift = brow_lift(c, line);
    if (lift > 0) {
      for (auto& p : line) p.y -= lift;
      cv::polylines(band, line, false, 255, 2 * c.len(0.09) + 1);
    }
    int x0 = line.front().x, x1 = line.front().x;
    for (const auto& p : line) x0 = std::min(x0, p.x), x1 = std::max(x1, p.x);
    x0 = std::max(0, x0 - c.len(0.05));
    x1 = std::min(c.size.width, x1 + c.len(0.05) + 1);
    if (x1 > x0) band(cv::Rect(x0, 0, x1 - x0, c.size.height)).copyTo(c.brow_band(cv::Rect(x0, 0, x1 - x0, c.size.height)), band(cv::Rect(x0, 0, x1 - x0, c.size.height)));
  }
  c.brow_band.setTo(0, c.eyes);
}

}  // namespace

Canvas make_canvas(const FaceInput& face, const Topology* topology, const ParseOptions& options) {
  check(face, topology);
  if (!(options.pixels_per_iod >= 8 && options.pixels_per_iod <= 512))
    throw Error("parse", "pixels_per_iod must be within 8 … 512");
  Canvas c;
  c.ppi = options.pixels_per_iod;
  c.size = canvas_size(c.ppi);
  const std::array<cv::Point2f, 68> lm = input_landmarks(face, topology);
  c.to_canvas = canvas_transform(lm, c.ppi, c.iod_px);
  for (size_t i = 0; i < 68; ++i) c.lm[i] = apply(c.to_canvas, lm[i]);
  if (face.xy.cols() > 0) {
    c.vertices.resize(static_cast<size_t>(face.xy.cols()));
    for (Eigen::Index v = 0; v < face.xy.cols(); ++v)
      c.vertices[static_cast<size_t>(v)] = apply(c.to_canvas, cv::Point2f(face.xy(0, v), face.xy(1, v)));
    c.visible = face.visible;
  }
  resample(c, face.image);
  prepare_lab_tables();
  cv::cvtColor(c.bgr, c.lab, cv::COLOR_BGR2Lab);
  draw_zones(c, topology);
  c.face &= c.in_frame;
  return c;
}

cv::Mat rect_mask(const Canvas& c, double u0, double u1, double v0, double v1) {
  cv::Mat m = cv::Mat::zeros(c.size, CV_8U);
  const cv::Point2f a = c.px(u0, v0), b = c.px(u1, v1);
  cv::rectangle(m, cv::Point(cvRound(a.x), cvRound(a.y)), cv::Point(cvRound(b.x), cvRound(b.y)), 255, cv::FILLED);
  return m;
}

// The brows' inner four fifths (canvas columns from landmark 18 to 21 and
// 22 to 25): a brow's outer end is where the hair over a temple crosses the
// band, and its colour in the brow model would let a strand pass for brow.
cv::Mat brow_core(const Canvas& c) {
  cv::Mat m = cv::Mat::zeros(c.size, CV_8U);
  for (const auto& [a, b] : {std::pair{18, 21}, std::pair{22, 25}}) {
    const int x0 = std::clamp(cvRound(std::min(c.lm[static_cast<size_t>(a)].x, c.lm[static_cast<size_t>(b)].x)), 0, c.size.width);
    const int x1 = std::clamp(cvRound(std::max(c.lm[static_cast<size_t>(a)].x, c.lm[static_cast<size_t>(b)].x)), x0, c.size.width);
    m(cv::Rect(x0, 0, x1 - x0, c.size.height)).setTo(255);
  }
  return m;
}

cv::Mat ridge_map(const Canvas& c) {
  cv::Mat l;
  cv::extractChannel(c.lab, l, 0);
  const int k = 2 * (c.len(0.08) / 2) + 1;
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, {std::max(3, k), std::max(3, k)});
  cv::Mat black, top;
  cv::morphologyEx(l, black, cv::MORPH_BLACKHAT, kernel);
  cv::morphologyEx(l, top, cv::MORPH_TOPHAT, kernel);
  cv::Mat r;
  cv::addWeighted(black, 1.0, top, 0.5, 0, r, CV_32F);
  return r;
}

cv::Mat glasses_zone(const Canvas& c) {
  cv::Mat z = cv::Mat::zeros(c.size, CV_8U);
  for (double s : {-1.0, 1.0}) {
    const cv::Point2f e = c.px(0.5 * s, 0.03);
    cv::ellipse(z, cv::Point(cvRound(e.x), cvRound(e.y)), cv::Size(c.len(0.56), c.len(0.42)), 0, 0, 360, 255, cv::FILLED);
  }
  z |= rect_mask(c, -0.2, 0.2, -0.2, 0.2);    // the bridge
  z |= rect_mask(c, -1.3, -0.9, -0.25, 0.12);  // the temples
  z |= rect_mask(c, 0.9, 1.3, -0.25, 0.12);
  cv::Mat eyes;
  cv::dilate(c.eyes, eyes, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * c.len(0.03) + 1, 2 * c.len(0.03) + 1}));
  z.setTo(0, eyes);
  z &= c.in_frame;
  return z;
}

double column_max_mean(const Canvas& c, const cv::Mat& ridge, double u0, double u1, double v0, double v1) {
  const int y0 = std::clamp(cvRound(c.px(0, v0).y), 0, c.size.height - 1);
  const int y1 = std::clamp(cvRound(c.px(0, v1).y), 0, c.size.height - 1);
  double sum = 0;
  int n = 0;
  for (double s : {-1.0, 1.0}) {
    int x0 = cvRound(c.px(s * u0, 0).x), x1 = cvRound(c.px(s * u1, 0).x);
    if (x0 > x1) std::swap(x0, x1);
    for (int x = std::max(0, x0); x <= std::min(c.size.width - 1, x1); ++x) {
      float best = 0;
      bool any = false;
      for (int y = y0; y <= y1; ++y)
        if (c.in_frame.at<uint8_t>(y, x)) best = std::max(best, ridge.at<float>(y, x)), any = true;
      if (any) sum += best, ++n;
    }
  }
  return n ? sum / n : 0;
}

double glasses_score(const Canvas& c, const cv::Mat& ridge) {
  const double bridge = column_max_mean(c, ridge, 0.0, 0.08, -0.2, 0.2);
  const double under = column_max_mean(c, ridge, 0.3, 0.7, 0.2, 0.48);
  const double cheek = column_max_mean(c, ridge, 0.3, 0.7, 0.55, 0.8);
  return (bridge + under) / (2 * cheek + 2);
}

}  // namespace facebooth::parse_detail

namespace facebooth {

cv::Rect parse_footprint(const FaceInput& face, const Topology* topology, const ParseOptions& options) {
  using namespace parse_detail;
  double iod_px = 0;
  const cv::Matx23d m = canvas_transform(input_landmarks(face, topology), options.pixels_per_iod, iod_px);
  return footprint(m, canvas_size(options.pixels_per_iod));
}

}  // namespace facebooth
