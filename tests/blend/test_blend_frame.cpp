// blend_frame on the default model's mesh, projected frontally into 640×480.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "blend_test_util.h"
#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"

using namespace facebooth;
using fbblend::Poly;

namespace {

const cv::Size kSize(640, 480);

// A textured target in [55, 185] per channel.
cv::Mat textured_target() {
  cv::Mat t(kSize, CV_8UC3);
  for (int y = 0; y < t.rows; ++y)
    for (int x = 0; x < t.cols; ++x)
      for (int c = 0; c < 3; ++c)
        t.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uint8_t>(120 + 45 * std::sin(0.21 * x + c) * std::cos(0.17 * y - c) +
                                                              20 * std::sin(0.05 * (x + y)));
  return t;
}

// target + f(x, y) per channel, rounded to 8 bits.
template <class F>
cv::Mat offset(const cv::Mat& target, F f) {
  cv::Mat s = target.clone();
  for (int y = 0; y < s.rows; ++y)
    for (int x = 0; x < s.cols; ++x) {
      const cv::Vec3d o = f(x, y);
      for (int c = 0; c < 3; ++c) s.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uint8_t>(target.at<cv::Vec3b>(y, x)[c] + o[c]);
    }
  return s;
}

cv::Vec3d linear_offset(int x, int y) {  // +30 in blue with gradients, −20 in green with a gradient
  return {30 + 0.08 * (x - 320) + 0.05 * (y - 240), -20 + 0.03 * (x - 320), 0};
}

// The paper's membrane (out = S + r): the linear-offset properties below are its.
BlendOptions additive() {
  BlendOptions o;
  o.membrane = MembraneKind::Additive;
  return o;
}

BlendInput face_input(const cv::Mat& source, const cv::Mat& target) {
  const FaceModel& m = fbblend::default_model();
  BlendInput in;
  in.topology = &m.topology();
  in.xy = fbblend::frontal_mesh(m, kSize);
  in.source_label.assign(static_cast<size_t>(m.vertex_count()), 1);
  for (int32_t v : m.topology().boundary_loop) in.source_label[static_cast<size_t>(v)] = 0;
  in.aligned_source = source;
  in.target = target;
  return in;
}

struct Diff {
  double mean = 0, max = 0;
  int pixels = 0;
};
Diff diff_inside(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  Diff d;
  double sum = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x) {
      if (!mask.at<uint8_t>(y, x)) continue;
      for (int c = 0; c < 3; ++c) {
        const double e = std::abs(static_cast<double>(a.at<cv::Vec3b>(y, x)[c]) - b.at<cv::Vec3b>(y, x)[c]);
        sum += e;
        d.max = std::max(d.max, e);
      }
      ++d.pixels;
    }
  d.mean = d.pixels ? sum / (3.0 * d.pixels) : 0;
  return d;
}

int changed_outside(const BlendOutput& out, const cv::Mat& target) {
  int n = 0;
  for (int y = 0; y < target.rows; ++y)
    for (int x = 0; x < target.cols; ++x)
      n += !out.region.at<uint8_t>(y, x) && out.image.at<cv::Vec3b>(y, x) != target.at<cv::Vec3b>(y, x);
  return n;
}

}  // namespace

TEST_CASE("blend: a linear colour offset between source and target is cancelled by the membrane") {
  const cv::Mat target = textured_target();
  const cv::Mat source = offset(target, linear_offset);
  for (bool explicit_seam : {false, true}) {
    BlendInput in = face_input(source, target);
    if (explicit_seam) {  // the mask boundary as the seam, every vertex source-labelled
      in.seam_loops = {in.topology->boundary_loop};
      std::fill(in.source_label.begin(), in.source_label.end(), 1);
    }
    const BlendOutput out = blend_frame(in, additive());
    const Diff blended = diff_inside(out.image, target, out.region);
    const Diff raw = diff_inside(source, target, out.region);
    INFO((explicit_seam ? "boundary-loop seam" : "derived seam") << ": " << out.seam_vertices << " seam vertices, "
         << out.region_vertices << " region vertices, " << blended.pixels << " px; |out − T| mean " << blended.mean
         << " max " << blended.max << "; |S − T| mean " << raw.mean);
    CHECK(blended.pixels > 40000);
    CHECK(out.seam_vertices >= 30);  // the default mesh's boundary has 36 vertices
    CHECK(blended.mean < 1.0);
    CHECK(blended.max <= 3);
    CHECK(raw.mean > 15);
    CHECK(changed_outside(out, target) == 0);
  }
}

TEST_CASE("blend: source identical to target gives the target exactly") {
  const cv::Mat target = textured_target();
  const BlendOutput out = blend_frame(face_input(target.clone(), target), additive());
  CHECK(cv::countNonZero(out.region) > 40000);
  CHECK(cv::norm(out.image, target, cv::NORM_INF) == 0);
  CHECK(psnr_inside(out.image, target, out.region) >= 40);
  CHECK(cv::norm(out.membrane, cv::NORM_INF) == 0);
}

TEST_CASE("blend: pixels outside the region are never changed, the region is the triangles' raster") {
  const cv::Mat target = textured_target();
  cv::Mat noise(kSize, CV_8UC3);
  cv::randu(noise, 0, 256);
  BlendInput in = face_input(noise, target);
  const BlendOutput out = blend_frame(in, additive());
  CHECK(changed_outside(out, target) == 0);
  // The membrane covers the region's box; the region has nothing outside it.
  REQUIRE(out.membrane.size() == out.box.size());
  CHECK(cv::countNonZero(out.region) == cv::countNonZero(out.region(out.box)));
  const Diff inside = diff_inside(out.image, target, out.region);
  CHECK(inside.mean > 20);  // noise came through
  // Twin of the raster: the same triangles filled by OpenCV at 1/16 px.
  cv::Mat twin = cv::Mat::zeros(kSize, CV_8U);
  for (const auto& t : in.topology->triangles) {
    if (!in.source_label[static_cast<size_t>(t[0])] || !in.source_label[static_cast<size_t>(t[1])] ||
        !in.source_label[static_cast<size_t>(t[2])])
      continue;
    cv::Point p[3];
    for (int k = 0; k < 3; ++k) p[k] = cv::Point(cvRound(in.xy(0, t[static_cast<size_t>(k)]) * 16), cvRound(in.xy(1, t[static_cast<size_t>(k)]) * 16));
    cv::fillConvexPoly(twin, p, 3, cv::Scalar(255), cv::LINE_8, 4);
  }
  // The feather: α = min(1, d / 3) with d OpenCV's chessboard distance to the outside.
  cv::Mat d;
  cv::distanceTransform(out.region, d, cv::DIST_C, 3);
  double worst_feather = 0;
  int ring1 = 0;
  for (int y = 0; y < kSize.height; ++y)
    for (int x = 0; x < kSize.width; ++x) {
      if (!out.region.at<uint8_t>(y, x)) continue;
      const double alpha = std::min(1.0, d.at<float>(y, x) / 3.0);
      ring1 += d.at<float>(y, x) == 1;
      // S + r kept in range: below 0 by one factor on r for all three channels
      // (the hue of S), past 255 by one factor on the corrected pixel (its hue).
      const cv::Vec3f r = out.membrane_at(x, y);
      const cv::Vec3b sv = noise.at<cv::Vec3b>(y, x);
      double scale = 1;
      for (int c = 0; c < 3; ++c)
        if (sv[c] + r[c] < 0 && r[c] < 0) scale = std::min(scale, -sv[c] / static_cast<double>(r[c]));
      cv::Vec3d corrected;
      for (int c = 0; c < 3; ++c) corrected[c] = sv[c] + scale * r[c];
      const double top = std::max({corrected[0], corrected[1], corrected[2]});
      if (top > 255) corrected *= 255 / top;
      for (int c = 0; c < 3; ++c) {
        const double t = target.at<cv::Vec3b>(y, x)[c];
        const double want = cv::saturate_cast<uint8_t>(t + alpha * (corrected[c] - t));
        worst_feather = std::max(worst_feather, std::abs(out.image.at<cv::Vec3b>(y, x)[c] - want));
      }
    }
  INFO("feather: " << ring1 << " px on the outer ring, max error " << worst_feather);
  CHECK(ring1 > 500);
  CHECK(worst_feather <= 1);
  const int ours = cv::countNonZero(out.region), theirs = cv::countNonZero(twin);
  cv::Mat sym;
  cv::bitwise_xor(out.region, twin, sym);
  INFO("region " << ours << " px, OpenCV raster " << theirs << " px, symmetric difference " << cv::countNonZero(sym));
  CHECK(std::abs(ours - theirs) < 0.01 * theirs);
  CHECK(cv::countNonZero(sym) < 0.02 * theirs);
}

TEST_CASE("blend: the membrane equals the brute-force MVC interpolant of 3x3-mean seam differences") {
  const cv::Mat target = textured_target();
  const cv::Mat source = offset(target, [](int x, int y) {
    return cv::Vec3d(40 * std::sin(x / 60.0) * std::cos(y / 50.0), 25 * std::cos(x / 40.0), -15 + 0.002 * (x - 320) * (y - 240) / 10);
  });
  BlendInput in = face_input(source, target);
  in.seam_loops = {in.topology->boundary_loop};
  std::fill(in.source_label.begin(), in.source_label.end(), 1);
  BlendOptions hard = additive();
  hard.feather_px = 0;
  hard.seam_median = 0;  // the paper's formula exactly (no outlier filter)
  const BlendOutput out = blend_frame(in, hard);

  Poly seam;
  std::vector<Eigen::Vector3d> d;
  for (int32_t v : in.topology->boundary_loop) {
    const double x = in.xy(0, v), y = in.xy(1, v);
    seam.emplace_back(x, y);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) sum += fbblend::bilinear(target, x + dx, y + dy) - fbblend::bilinear(source, x + dx, y + dy);
    d.push_back(sum / 9);
  }
  const size_t k = static_cast<size_t>(in.xy.cols());
  std::vector<Eigen::Vector3d> r(k);
  for (size_t v = 0; v < k; ++v) r[v] = Eigen::Vector3d::Constant(std::nan(""));
  for (size_t i = 0; i < in.topology->boundary_loop.size(); ++i) r[static_cast<size_t>(in.topology->boundary_loop[i])] = d[i];
  for (size_t v = 0; v < k; ++v) {
    if (!std::isnan(r[v](0))) continue;  // on the seam: the boundary value itself
    const Eigen::VectorXd l = fbblend::twin_mvc(Eigen::Vector2d(in.xy(0, static_cast<Eigen::Index>(v)), in.xy(1, static_cast<Eigen::Index>(v))), {seam});
    r[v].setZero();
    for (Eigen::Index i = 0; i < l.size(); ++i) r[v] += l(i) * d[static_cast<size_t>(i)];
  }
  // Compare at the pixel nearest each triangle's centroid, if only that triangle covers it.
  cv::Mat cover = cv::Mat::zeros(kSize, CV_32S);
  auto bary = [&](const std::array<int32_t, 3>& t, double x, double y, Eigen::Vector3d& l) {
    const Eigen::Vector2d a(in.xy(0, t[0]), in.xy(1, t[0])), b(in.xy(0, t[1]), in.xy(1, t[1])), c(in.xy(0, t[2]), in.xy(1, t[2]));
    const Eigen::Vector2d p(x, y);
    const double area = fbblend::cross(b - a, c - a);
    l = Eigen::Vector3d(fbblend::cross(c - b, p - b), fbblend::cross(a - c, p - c), fbblend::cross(b - a, p - a)) / area;
    return l.minCoeff() >= -1e-9;
  };
  for (const auto& t : in.topology->triangles)
    for (int y = 0; y < kSize.height; y += 1) {
      const double ymin = std::min({in.xy(1, t[0]), in.xy(1, t[1]), in.xy(1, t[2])}), ymax = std::max({in.xy(1, t[0]), in.xy(1, t[1]), in.xy(1, t[2])});
      if (y < ymin - 1 || y > ymax + 1) continue;
      for (int x = static_cast<int>(std::min({in.xy(0, t[0]), in.xy(0, t[1]), in.xy(0, t[2])})) - 1;
           x <= static_cast<int>(std::max({in.xy(0, t[0]), in.xy(0, t[1]), in.xy(0, t[2])})) + 1; ++x) {
        Eigen::Vector3d l;
        if (bary(t, x, y, l)) cover.at<int>(y, x) += 1;
      }
    }
  double worst_membrane = 0, worst_image = 0;
  int compared = 0;
  for (const auto& t : in.topology->triangles) {
    const double cx = (in.xy(0, t[0]) + in.xy(0, t[1]) + in.xy(0, t[2])) / 3, cy = (in.xy(1, t[0]) + in.xy(1, t[1]) + in.xy(1, t[2])) / 3;
    const int x = static_cast<int>(std::lround(cx)), y = static_cast<int>(std::lround(cy));
    Eigen::Vector3d l;
    if (!bary(t, x, y, l) || cover.at<int>(y, x) != 1) continue;
    const Eigen::Vector3d want = l(0) * r[static_cast<size_t>(t[0])] + l(1) * r[static_cast<size_t>(t[1])] + l(2) * r[static_cast<size_t>(t[2])];
    const cv::Vec3f got = out.membrane_at(x, y);
    for (int c = 0; c < 3; ++c) {
      worst_membrane = std::max(worst_membrane, std::abs(got[c] - want(c)));
      const double img = cv::saturate_cast<uint8_t>(source.at<cv::Vec3b>(y, x)[c] + want(c));
      const double e = std::abs(out.image.at<cv::Vec3b>(y, x)[c] - img);
      REQUIRE(std::isfinite(want(c)));
      worst_image = std::max(worst_image, e);
    }
    ++compared;
  }
  INFO(compared << " triangle centres compared: max |membrane − twin| " << worst_membrane << ", max image difference " << worst_image);
  CHECK(compared > 300);
  CHECK(worst_membrane < 1e-3);
  CHECK(worst_image <= 1);
}

TEST_CASE("blend: invisible vertices leave the region and the linear offset still cancels") {
  const cv::Mat target = textured_target();
  const cv::Mat source = offset(target, linear_offset);
  BlendInput in = face_input(source, target);
  const BlendOutput all = blend_frame(in, additive());
  in.visible.assign(in.source_label.size(), 1);
  for (size_t v = 0; v < in.visible.size(); ++v) in.visible[v] = in.xy(0, static_cast<Eigen::Index>(v)) > 280;  // head turned
  const BlendOutput part = blend_frame(in, additive());
  const Diff d = diff_inside(part.image, target, part.region);
  INFO("region " << cv::countNonZero(part.region) << " px of " << cv::countNonZero(all.region) << "; mean |out − T| " << d.mean);
  CHECK(cv::countNonZero(part.region) < 0.8 * cv::countNonZero(all.region));
  CHECK(cv::countNonZero(part.region) > 0.3 * cv::countNonZero(all.region));
  for (int y = 0; y < kSize.height; ++y)
    for (int x = 0; x < 270; ++x) REQUIRE(part.region.at<uint8_t>(y, x) == 0);
  CHECK(d.mean < 1.0);
  CHECK(changed_outside(part, target) == 0);
}

TEST_CASE("blend: source_region_loops walks the boundary of the source triangles") {
  const FaceModel& m = fbblend::default_model();
  std::vector<uint8_t> all(static_cast<size_t>(m.vertex_count()), 1);
  const auto loops = source_region_loops(m.topology(), all);
  REQUIRE(loops.size() == 1);
  CHECK(loops[0].size() == m.topology().boundary_loop.size());
  std::vector<int32_t> a = loops[0], b = m.topology().boundary_loop;
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  CHECK(a == b);
  // Unlabel one interior vertex: a hole appears around it (its one-ring).
  std::vector<uint8_t> holed = all;
  const int32_t centre = m.topology().landmarks[30];  // nose tip
  holed[static_cast<size_t>(centre)] = 0;
  const auto loops2 = source_region_loops(m.topology(), holed);
  REQUIRE(loops2.size() == 2);
  int ring = 0;
  for (const auto& t : m.topology().triangles) ring += (t[0] == centre || t[1] == centre || t[2] == centre);
  CHECK(static_cast<int>(loops2[1].size()) == ring);
  CHECK(std::find(loops2[1].begin(), loops2[1].end(), centre) == loops2[1].end());
}

TEST_CASE("blend: a hole in the source region (one target vertex) still cancels a linear offset") {
  const cv::Mat target = textured_target();
  const cv::Mat source = offset(target, linear_offset);
  BlendInput in = face_input(source, target);
  in.source_label[static_cast<size_t>(in.topology->landmarks[30])] = 0;
  const BlendOutput out = blend_frame(in, additive());
  const Diff d = diff_inside(out.image, target, out.region);
  INFO("mean |out − T| " << d.mean << " max " << d.max);
  CHECK(d.mean < 1.0);
  CHECK(changed_outside(out, target) == 0);
}

TEST_CASE("blend: bad input is a one-line Error") {
  const cv::Mat target = textured_target();
  BlendInput in = face_input(target.clone(), target);
  BlendInput wrong = in;
  wrong.source_label.pop_back();
  CHECK_THROWS_AS(blend_frame(wrong, additive()), Error);
  wrong = in;
  wrong.aligned_source = cv::Mat(10, 10, CV_8UC3);
  CHECK_THROWS_AS(blend_frame(wrong, additive()), Error);
  wrong = in;
  wrong.topology = nullptr;
  CHECK_THROWS_AS(blend_frame(wrong, additive()), Error);
  wrong = in;
  wrong.seam_loops = {{0, 1, 100000}};
  CHECK_THROWS_AS(blend_frame(wrong, additive()), Error);
  wrong = in;
  std::fill(wrong.source_label.begin(), wrong.source_label.end(), 0);
  const BlendOutput none = blend_frame(wrong, additive());  // nothing source-labelled: the target
  CHECK(cv::countNonZero(none.region) == 0);
  CHECK(cv::norm(none.image, target, cv::NORM_INF) == 0);
}

TEST_CASE("blend: draw_membrane shows |r| inside the region and the dimmed frame outside") {
  const cv::Mat target = textured_target();
  const BlendOutput out = blend_frame(face_input(offset(target, linear_offset), target), additive());
  const cv::Mat pic = draw_membrane(out);
  REQUIRE(pic.size() == target.size());
  REQUIRE(pic.type() == CV_8UC3);
  // Far from the region and the label: 40 % of the composite.
  const cv::Vec3b far = pic.at<cv::Vec3b>(470, 630), src = out.image.at<cv::Vec3b>(470, 630);
  for (int c = 0; c < 3; ++c) CHECK(std::abs(far[c] - 0.4 * src[c]) <= 1);
  // Inside: the colour map differs from the dimmed composite.
  cv::Mat inner;
  cv::erode(out.region, inner, cv::Mat(), cv::Point(-1, -1), 3);
  cv::Mat dimmed;
  out.image.convertTo(dimmed, -1, 0.4);
  cv::Mat changed;
  cv::absdiff(pic, dimmed, changed);
  cv::cvtColor(changed, changed, cv::COLOR_BGR2GRAY);
  changed &= inner;
  CHECK(cv::countNonZero(changed > 10) > 0.9 * cv::countNonZero(inner));
  if (const char* dir = std::getenv("FACEBOOTH_BLEND_DEBUG_DIR")) cv::imwrite(std::string(dir) + "/membrane_linear.png", pic);
}

TEST_CASE("blend: no pixel the aligned source does not cover is composited, even inside the region") {
  const cv::Mat target = textured_target();
  cv::Mat source = offset(target, [](int, int) { return cv::Vec3d(10, -5, 8); });
  // A known uncovered area inside the face: black in the aligned source, 0 in its validity.
  const cv::Rect hole(300, 220, 30, 25);
  source(hole).setTo(cv::Scalar(0, 0, 0));
  cv::Mat valid(kSize, CV_8U, cv::Scalar(255));
  valid(hole).setTo(0);
  BlendInput in = face_input(source, target);
  in.valid = valid;
  const BlendOutput out = blend_frame(in, additive());
  REQUIRE(cv::countNonZero(out.region) > 20000);
  CHECK(cv::countNonZero(out.region(hole)) == 0);
  // The hole shows the target, never black.
  cv::Mat diff;
  cv::absdiff(out.image(hole), target(hole), diff);
  CHECK(cv::norm(diff, cv::NORM_INF) == 0);
  // Without the validity mask the black would have been composited.
  const BlendOutput naive = blend_frame(face_input(source, target), additive());
  cv::Mat grey;
  cv::cvtColor(naive.image(hole), grey, cv::COLOR_BGR2GRAY);
  CHECK(cv::countNonZero(grey < 60) > 500);
}

TEST_CASE("blend: an outlier seam difference cannot blow the membrane, and the result keeps its hue") {
  const cv::Mat target = textured_target();
  const cv::Mat source = offset(target, [](int, int) { return cv::Vec3d(-12, 6, 4); });
  BlendInput in = face_input(source, target);
  const size_t k = static_cast<size_t>(in.xy.cols());
  // Robust differences (+12, −6, −4) everywhere, one vertex on the seam 200 levels off (a specular spot).
  in.seam_difference.assign(k, cv::Vec3f(12, -6, -4));
  const std::vector<int32_t>& loop = in.topology->boundary_loop;
  // The seam runs one ring inside the boundary (boundary vertices are target): pick a vertex of it.
  const auto loops = source_region_loops(*in.topology, in.source_label);
  REQUIRE(!loops.empty());
  in.seam_difference[static_cast<size_t>(loops[0][loops[0].size() / 2])] = cv::Vec3f(200, 200, 200);
  (void)loop;
  BlendOptions o = additive();
  o.feather_px = 0;
  const BlendOutput out = blend_frame(in, o);
  double lo, hi;
  std::vector<cv::Mat> ch;
  REQUIRE(out.membrane.size() == out.box.size());
  cv::split(out.membrane, ch);
  cv::minMaxLoc(ch[0], &lo, &hi, nullptr, nullptr, out.region(out.box));
  CHECK(hi == Approx(12).margin(1e-3));  // the spike was rejected: the membrane is the plain offset
  CHECK(lo == Approx(12).margin(1e-3));
  // Without the filter, the spike is bounded by the seam's own range, never beyond.
  o.seam_median = 0;
  const BlendOutput raw = blend_frame(in, o);
  cv::split(raw.membrane, ch);
  cv::minMaxLoc(ch[0], &lo, &hi, nullptr, nullptr, raw.region(raw.box));
  CHECK(hi <= 200 + 1e-3);
  CHECK(hi > 30);
  // Hue: a bright source pushed past 255 is scaled down whole (here r is a
  // fifth of S, so the corrected pixel has S's hue too).
  cv::Mat bright(kSize, CV_8UC3, cv::Scalar(100, 150, 240));
  BlendInput b = face_input(bright, cv::Mat(kSize, CV_8UC3, cv::Scalar(100, 150, 240)));
  b.seam_difference.assign(k, cv::Vec3f(20, 30, 48));  // r = (20, 30, 48): red would reach 288
  const BlendOutput bo = blend_frame(b, o);
  const cv::Point c(320, 240);
  REQUIRE(bo.region.at<uint8_t>(c) == 255);
  const cv::Vec3b px = bo.image.at<cv::Vec3b>(c);
  // (120, 180, 288) · 255/288: (106.25, 159.4, 255)
  CHECK(px[2] == 255);
  CHECK(std::abs(px[0] - 106) <= 1);
  CHECK(std::abs(px[1] - 159) <= 1);
}

// --- the ratio membrane (out = (S + ε)·exp(r/L) − ε) ---------------------------

namespace {

// (T + ε)/c(x, y) − ε per channel: the source under a light c times dimmer.
template <class F>
cv::Mat dimmed(const cv::Mat& target, F c) {
  cv::Mat s = target.clone();
  for (int y = 0; y < s.rows; ++y)
    for (int x = 0; x < s.cols; ++x) {
      const cv::Vec3d f = c(x, y);
      for (int ch = 0; ch < 3; ++ch)
        s.at<cv::Vec3b>(y, x)[ch] =
            cv::saturate_cast<uint8_t>((target.at<cv::Vec3b>(y, x)[ch] + kRatioEpsilon) / f[ch] - kRatioEpsilon);
    }
  return s;
}

}  // namespace

TEST_CASE("blend, ratio membrane: source identical to target gives the target exactly") {
  const cv::Mat target = textured_target();
  const BlendOutput out = blend_frame(face_input(target.clone(), target));
  REQUIRE(cv::countNonZero(out.region) > 40000);
  CHECK(cv::norm(out.image, target, cv::NORM_INF) == 0);
}

TEST_CASE("blend, ratio membrane: a smooth light factor between source and target is cancelled") {
  const cv::Mat target = textured_target();
  // 1.3× dimmer in red, 1.15× in green with a left-right gradient, 0.9× in blue.
  const cv::Mat source = dimmed(target, [](int x, int y) {
    return cv::Vec3d(0.9, std::exp(0.14 + 0.0006 * (x - 320)), std::exp(0.26 + 0.0003 * (y - 240)));
  });
  const BlendOutput out = blend_frame(face_input(source, target));
  const Diff raw = diff_inside(source, target, out.region), blended = diff_inside(out.image, target, out.region);
  INFO("mean |S − T| " << raw.mean << ", mean |out − T| " << blended.mean << " max " << blended.max);
  REQUIRE(raw.mean > 10);
  CHECK(blended.mean < 1.0);
  CHECK(blended.max <= 4);
  // The additive membrane cannot cancel a factor on a textured face: its
  // residual follows the texture.
  const Diff add = diff_inside(blend_frame(face_input(source, target), additive()).image, target, out.region);
  CHECK(add.mean > 2 * blended.mean);
}

TEST_CASE("blend, ratio membrane: a dark feature keeps its contrast under a brighter target light") {
  // Skin 160 with a dark brow 50 in the source; the target's skin is 200 (no
  // brow: the seam only sees skin). Ratio: the brow becomes (50 + ε)·216/176 − ε
  // ≈ 65; additive would lift it by the full 40 levels to 90.
  cv::Mat source(kSize, CV_8UC3, cv::Scalar::all(160)), target(kSize, CV_8UC3, cv::Scalar::all(200));
  const cv::Rect brow(280, 200, 80, 20);
  source(brow).setTo(cv::Scalar::all(50));
  BlendOptions o;
  o.feather_px = 0;
  const BlendOutput out = blend_frame(face_input(source, target), o);
  REQUIRE(out.region.at<uint8_t>(210, 320) == 255);
  const double expect = (50 + kRatioEpsilon) * (200 + kRatioEpsilon) / (160 + kRatioEpsilon) - kRatioEpsilon;
  const cv::Vec3b b = out.image.at<cv::Vec3b>(210, 320), skin = out.image.at<cv::Vec3b>(300, 320);
  INFO("brow " << int(b[0]) << " (expected " << expect << "), skin " << int(skin[0]));
  CHECK(std::abs(b[0] - expect) <= 1.5);
  CHECK(std::abs(skin[0] - 200) <= 1);
  const cv::Vec3b a = blend_frame(face_input(source, target), [] {
                        BlendOptions x = additive();
                        x.feather_px = 0;
                        return x;
                      }()).image.at<cv::Vec3b>(210, 320);
  CHECK(std::abs(a[0] - 90) <= 1);
}

TEST_CASE("blend, ratio membrane: a brightening past 255 is scaled down whole, keeping its hue") {
  const cv::Mat bright(kSize, CV_8UC3, cv::Scalar(100, 150, 240));
  BlendInput b = face_input(bright, bright.clone());
  const size_t k = static_cast<size_t>(b.xy.cols());
  // ×1.25 in all three (r = L ln 1.25): red (240 + ε)·1.25 − ε = 304 would pass 255.
  const float r = static_cast<float>(kRatioUnits * std::log(1.25));
  b.seam_difference.assign(k, cv::Vec3f(r, r, r));
  BlendOptions o;
  o.feather_px = 0;
  const BlendOutput out = blend_frame(b, o);
  const cv::Point c(320, 240);
  REQUIRE(out.region.at<uint8_t>(c) == 255);
  const cv::Vec3b px = out.image.at<cv::Vec3b>(c);
  // The corrected pixel ((100 + ε)·1.25 − ε, (150 + ε)·1.25 − ε, 304) times 255/304.
  const double f = 255 / ((240 + kRatioEpsilon) * 1.25 - kRatioEpsilon);
  CHECK(px[2] >= 254);
  CHECK(std::abs(px[0] - ((100 + kRatioEpsilon) * 1.25 - kRatioEpsilon) * f) <= 1);
  CHECK(std::abs(px[1] - ((150 + kRatioEpsilon) * 1.25 - kRatioEpsilon) * f) <= 1);
}

TEST_CASE("blend: a highlight takes the skin's colour correction, with no edge where a channel reaches 255") {
  // vr_4 -> d10's chin: the source's red at 254-255 on a highlight, the membrane
  // +27 blue, +29 green, +5 red there. Shortening r to keep red in range gave
  // the highlight back the source's own pink with a hard edge; scaling the
  // corrected pixel keeps the correction. Source red rises from 235 to 255
  // across the face; green and blue are the chin's.
  cv::Mat source(kSize, CV_8UC3);
  for (int y = 0; y < kSize.height; ++y)
    for (int x = 0; x < kSize.width; ++x)
      source.at<cv::Vec3b>(y, x) = cv::Vec3b(180, 170, cv::saturate_cast<uint8_t>(235 + (x - 220) / 10));
  for (const MembraneKind kind : {MembraneKind::Additive, MembraneKind::Ratio}) {
    BlendInput b = face_input(source, source.clone());
    const size_t k = static_cast<size_t>(b.xy.cols());
    const cv::Vec3f bgr(27, 29, 5);  // levels; as L·ln of the same brightening at the chin for the ratio form
    const cv::Vec3f d = kind == MembraneKind::Additive
                            ? bgr
                            : cv::Vec3f(static_cast<float>(kRatioUnits * std::log((180 + 27 + kRatioEpsilon) / (180 + kRatioEpsilon))),
                                        static_cast<float>(kRatioUnits * std::log((170 + 29 + kRatioEpsilon) / (170 + kRatioEpsilon))),
                                        static_cast<float>(kRatioUnits * std::log((250 + 5 + kRatioEpsilon) / (250 + kRatioEpsilon))));
    b.seam_difference.assign(k, d);
    BlendOptions o;
    o.membrane = kind;
    o.feather_px = 0;
    const BlendOutput out = blend_frame(b, o);
    // Along the row through the middle, where source red crosses 250 → 255:
    // green and blue never fall back towards the source's, and step by at
    // most a level from one column to the next.
    int inside = 0, corrected = 0;
    double worst_step = 0;
    cv::Vec3b prev;
    bool have_prev = false;
    for (int x = 260; x < 420; ++x) {
      if (!out.region.at<uint8_t>(240, x)) {
        have_prev = false;
        continue;
      }
      ++inside;
      const cv::Vec3b px = out.image.at<cv::Vec3b>(240, x);
      if (px[0] >= 180 + 20 && px[1] >= 170 + 22) ++corrected;
      if (have_prev)
        for (int c = 0; c < 2; ++c) worst_step = std::max(worst_step, std::abs(double(px[c]) - prev[c]));
      prev = px;
      have_prev = true;
    }
    INFO((kind == MembraneKind::Additive ? "additive" : "ratio") << ": " << corrected << " of " << inside
                                                                    << " px corrected, largest step " << worst_step);
    REQUIRE(inside > 100);
    CHECK(corrected == inside);
    CHECK(worst_step <= 1);
  }
}

TEST_CASE("blend: untrusted seam differences are bridged from their trusted neighbours on the loop") {
  const cv::Mat target = textured_target();
  BlendInput in = face_input(target.clone(), target);
  const size_t k = static_cast<size_t>(in.xy.cols());
  in.seam_difference.assign(k, cv::Vec3f(12, -6, -4));
  const auto loops = source_region_loops(*in.topology, in.source_label);
  REQUIRE(!loops.empty());
  // A third of the seam runs over hair: 90 levels off, a run far longer than
  // the Hampel window, so without trust flags it moves the membrane.
  in.seam_trusted.assign(k, 1);
  const std::vector<int32_t>& loop = loops[0];
  for (size_t i = 0; i < loop.size() / 3; ++i) {
    in.seam_difference[static_cast<size_t>(loop[i])] = cv::Vec3f(90, 90, 90);
    in.seam_trusted[static_cast<size_t>(loop[i])] = 0;
  }
  BlendOptions o = additive();
  o.feather_px = 0;
  const VertexMembrane trusted = vertex_membrane(in, o);
  double worst = 0;
  for (size_t v = 0; v < k; ++v)
    if (trusted.in_region[v]) worst = std::max(worst, cv::norm(trusted.r[v] - cv::Vec3f(12, -6, -4), cv::NORM_INF));
  CHECK(worst < 1e-3);
  in.seam_trusted.clear();
  const VertexMembrane all = vertex_membrane(in, o);
  double moved = 0;
  for (size_t v = 0; v < k; ++v)
    if (all.in_region[v]) moved = std::max(moved, static_cast<double>(all.r[v][0]) - 12);
  CHECK(moved > 8);  // the whole-seam clamp holds it to 10 levels, but cannot take it out
  in.seam_trusted.assign(3, 1);
  CHECK_THROWS_AS(vertex_membrane(in, o), Error);
}

TEST_CASE("blend: with seam_chroma_reach the seam's colour stays at the seam, its brightness reaches the inside") {
  const cv::Mat target = textured_target();
  // The target 20 levels bluer and 20 less red than the source, the same grey.
  const cv::Mat source = offset(target, [](int, int) { return cv::Vec3d(-20, 0, 20); });
  const BlendInput in = face_input(source, target);
  BlendOptions paper = additive(), kept = additive();
  kept.seam_chroma_reach = 0.15;
  const VertexMembrane all = vertex_membrane(in, paper), seam_only = vertex_membrane(in, kept);
  const FaceModel& m = fbblend::default_model();
  // The seam's vertices (the source region's boundary) and the deepest inside one.
  std::vector<uint8_t> on_seam(all.r.size(), 0);
  for (const auto& loop : source_region_loops(m.topology(), in.source_label))
    for (int32_t v : loop) on_seam[static_cast<size_t>(v)] = 1;
  const Eigen::Vector2f centre = in.xy.rowwise().mean();
  size_t inside = 0;
  float nearest = std::numeric_limits<float>::infinity();
  for (size_t v = 0; v < all.r.size(); ++v)
    if (seam_only.in_region[v] && !on_seam[v] && (in.xy.col(static_cast<Eigen::Index>(v)) - centre).norm() < nearest)
      nearest = (in.xy.col(static_cast<Eigen::Index>(v)) - centre).norm(), inside = v;
  double seam_err = 0;
  int seam_n = 0;
  for (size_t v = 0; v < all.r.size(); ++v)
    if (on_seam[v] && seam_only.in_region[v]) seam_err = std::max(seam_err, cv::norm(all.r[v] - seam_only.r[v])), ++seam_n;
  const cv::Vec3f paper_inside = all.r[inside], kept_inside = seam_only.r[inside];
  const double grey = 0.114 * kept_inside[0] + 0.587 * kept_inside[1] + 0.299 * kept_inside[2];
  INFO("seam vertices " << seam_n << ", paper inside " << paper_inside << ", kept inside " << kept_inside);
  REQUIRE(seam_n > 20);
  CHECK(seam_err < 1e-3);                                        // the seam matches as the paper's does
  CHECK(std::abs(paper_inside[0] - 20) < 1.5);                   // the paper's spreads the colour over the face
  CHECK(std::abs(paper_inside[2] + 20) < 1.5);
  CHECK(std::abs(kept_inside[0] - kept_inside[2]) < 1.0);        // kept: a grey shift inside
  CHECK(std::abs(grey - (0.114 * 20 - 0.299 * 20)) < 1.0);       // of the seam's brightness
}
