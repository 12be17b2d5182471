// Spatial alignment (§5, Eq. 5): a procedurally textured face drawn in a source
// pose, aligned into a target pose, against the same texture drawn directly there.
#include <catch2/catch.hpp>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "pipeline/align/align.h"
#include "pipeline/align/raster.h"
#include "pipeline/common/error.h"
#include "test_face.h"

using namespace facebooth;

namespace {

const cv::Size kSize(640, 480);

// A smooth colour field over model space (cm): periods of 3–5 cm.
cv::Vec3b texture(const Eigen::Vector3f& X) {
  auto ch = [](double v) { return cv::saturate_cast<uint8_t>(128 + 100 * v); };
  return {ch(std::sin(1.3 * X.x() + 0.4 * X.z())), ch(std::sin(1.7 * X.y() + 0.5)),
          ch(std::cos(1.1 * X.x() - 1.4 * X.y() + 0.9 * X.z()))};
}

Pose pose(double yaw, double pitch, double roll, double s, Eigen::Vector2d t) {
  Pose p = Pose::frontal(s, t);
  p.R = p.R * (Eigen::AngleAxisd(yaw * M_PI / 180, Eigen::Vector3d::UnitY()) *
               Eigen::AngleAxisd(pitch * M_PI / 180, Eigen::Vector3d::UnitX()) *
               Eigen::AngleAxisd(roll * M_PI / 180, Eigen::Vector3d::UnitZ()))
                  .toRotationMatrix();
  return p;
}

Eigen::Matrix3Xf screen(const Eigen::VectorXf& f, const Pose& p) {
  Eigen::Matrix3Xf out(3, f.size() / 3);
  for (Eigen::Index i = 0; i < out.cols(); ++i) {
    const Eigen::Vector3d q = p.s * (p.R * f.segment<3>(3 * i).cast<double>());
    out.col(i) = Eigen::Vector3f(static_cast<float>(q.x() + p.t.x()), static_cast<float>(q.y() + p.t.y()), static_cast<float>(q.z()));
  }
  return out;
}

struct Drawn {
  cv::Mat image, mask;
};
// The texture drawn exactly: per pixel, the model-space point under it (barycentric).
Drawn draw(const Topology& topo, const Eigen::VectorXf& f, const Pose& p, cv::Size size = kSize) {
  const raster::ZBuffer z = raster::rasterise(topo.triangles, screen(f, p), size);
  Drawn d{cv::Mat(size, CV_8UC3, cv::Scalar(30, 60, 90)), cv::Mat::zeros(size, CV_8U)};
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const int t = z.triangle(x, y);
      if (t < 0) continue;
      const auto& tri = topo.triangles[static_cast<size_t>(t)];
      const cv::Vec2f b = z.bary.at<cv::Vec2f>(y - z.box.y, x - z.box.x);
      const Eigen::Vector3f X = (1 - b[0] - b[1]) * f.segment<3>(3 * tri[0]) + b[0] * f.segment<3>(3 * tri[1]) +
                                b[1] * f.segment<3>(3 * tri[2]);
      d.image.at<cv::Vec3b>(y, x) = texture(X);
      d.mask.at<uint8_t>(y, x) = 255;
    }
  return d;
}

// PSNR over `mask` (eroded by 2 px: the outermost pixels sample the face's edge).
double psnr(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask, int* pixels = nullptr) {
  cv::Mat m;
  cv::erode(mask, m, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  cv::Mat d;
  cv::absdiff(a, b, d);
  d.convertTo(d, CV_64FC3);
  d = d.mul(d);
  const int n = cv::countNonZero(m);
  if (pixels) *pixels = n;
  const cv::Scalar s = cv::sum(d.setTo(cv::Scalar::all(0), m == 0));
  const double mse = (s[0] + s[1] + s[2]) / (3.0 * std::max(n, 1));
  return 10 * std::log10(255.0 * 255.0 / std::max(mse, 1e-12));
}

const Eigen::VectorXf& face() {
  static const Eigen::VectorXf f = test::face_model().face(test::face_model().named_weights("id2", "smile", "aa"));
  return f;
}

}  // namespace

TEST_CASE("rasteriser: the nearest front-facing triangle wins, as a per-pixel brute force finds") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const cv::Size size(40, 30);
    Eigen::Matrix3Xf p(3, 30);
    for (Eigen::Index i = 0; i < p.cols(); ++i) p.col(i) = Eigen::Vector3f(-5 + 50 * u(rng), -5 + 40 * u(rng), 10 * u(rng));
    std::vector<std::array<int32_t, 3>> tris;
    for (int t = 0; t < 10; ++t) tris.push_back({3 * t, 3 * t + 1, 3 * t + 2});
    const raster::ZBuffer z = raster::rasterise(tris, p, size);
    int drawn = 0;
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x) {
        int best = -1;
        float best_z = std::numeric_limits<float>::infinity(), margin = 1;
        for (size_t t = 0; t < tris.size(); ++t) {
          const Eigen::Vector3f a = p.col(tris[t][0]), b = p.col(tris[t][1]), c = p.col(tris[t][2]);
          if (!raster::front_facing(a, b, c)) continue;
          auto e = [&](const Eigen::Vector3f& q, const Eigen::Vector3f& r) {
            return (r.x() - q.x()) * (static_cast<float>(y) - q.y()) - (r.y() - q.y()) * (static_cast<float>(x) - q.x());
          };
          // Front-facing (negative area): inside means every edge function ≤ 0.
          const float e0 = e(a, b), e1 = e(b, c), e2 = e(c, a);
          if (e0 > 0 || e1 > 0 || e2 > 0) continue;
          margin = std::min({margin, -e0, -e1, -e2});
          const float area2 = e(a, b) + e(b, c) + e(c, a);
          const float d = (e1 * a.z() + e2 * b.z() + e0 * c.z()) / area2;
          if (d < best_z) best_z = d, best = static_cast<int>(t);
        }
        if (margin < 1e-3f) continue;  // on an edge: either answer is right
        drawn += best >= 0;
        REQUIRE(z.triangle(x, y) == best);
        if (best >= 0) REQUIRE(z.depth_at(x, y) == Approx(best_z).margin(1e-3));
        if (best < 0) REQUIRE(z.depth_at(x, y) == std::numeric_limits<float>::infinity());
      }
    CHECK(drawn > 0);
  }
}

TEST_CASE("Eq. 5: a face aligned from a source pose reproduces the target-pose rendering (PSNR ≥ 30 dB)") {
  const Topology& topo = test::face_model().topology();
  const Pose src = pose(0, 0, 0, 14, {320, 170});  // the whole face in frame (18 cm tall)
  const Drawn source = draw(topo, face(), src);
  struct Case {
    const char* name;
    Pose target;
  };
  for (const Case& c : {Case{"frontal, moved and smaller", pose(0, 0, 0, 11, {300, 160})},
                        Case{"yaw 20, pitch -10, roll 8", pose(20, -10, 8, 13, {330, 180})},
                        Case{"yaw -25, pitch 12", pose(-25, 12, 0, 16, {310, 150})}}) {
    const AlignedFrame a = align_frame(topo, face(), src, source.image, c.target, kSize);
    const Drawn truth = draw(topo, face(), c.target);
    REQUIRE(a.image.size() == kSize);
    REQUIRE(a.coverage.type() == CV_8U);
    int n = 0;
    const double db = psnr(a.image, truth.image, a.coverage & truth.mask, &n);
    const double covered = cv::countNonZero(a.coverage) / static_cast<double>(cv::countNonZero(truth.mask));
    WARN(c.name << ": PSNR " << db << " dB over " << n << " pixels; coverage " << 100 * covered << " % of the face");
    CHECK(db >= 30);
    CHECK(covered > 0.97);
    CHECK(cv::countNonZero(a.coverage & ~truth.mask) < 0.002 * cv::countNonZero(truth.mask));
    // target_xy is Eq. 5 for every vertex.
    const Eigen::Matrix2Xd xy = project(c.target, face(), topo.regions.at("face"));
    CHECK((a.target_xy.cast<double>() - xy).cwiseAbs().maxCoeff() < 1e-3);
    // source_xy: every vertex in the source pose, where its texture is read.
    const Eigen::Matrix2Xd sxy = project(src, face(), topo.regions.at("face"));
    CHECK((a.source_xy.cast<double>() - sxy).cwiseAbs().maxCoeff() < 1e-3);
    // Black outside the coverage.
    cv::Mat grey;
    cv::cvtColor(a.image, grey, cv::COLOR_BGR2GRAY);
    CHECK(cv::countNonZero(grey & ~a.coverage) == 0);
  }
}

TEST_CASE("a turned head: the far cheek is hidden in the target and never textured from an occluded source") {
  const Topology& topo = test::face_model().topology();
  const auto K = static_cast<size_t>(face().size() / 3);
  const Pose frontal = pose(0, 0, 0, 16, {320, 150}), turned = pose(40, 0, 0, 16, {320, 150});
  const Drawn front_img = draw(topo, face(), frontal), turned_img = draw(topo, face(), turned);

  SECTION("target turned 40 degrees: far-side vertices invisible, nothing drawn outside the true face") {
    const AlignedFrame a = align_frame(topo, face(), frontal, front_img.image, turned, kSize);
    const AlignedFrame f = align_frame(topo, face(), frontal, front_img.image, frontal, kSize);
    // The far half: the model's x sign that the turn moves away from the camera (+z on screen).
    const double away = turned.R(2, 0);
    const float mid_x = face()(3 * topo.landmarks[27]);  // the nose bridge: the face's mid-sagittal plane
    int hidden = 0, hidden_far = 0, visible_front = 0;
    for (size_t v = 0; v < K; ++v) {
      visible_front += f.visible[v];
      if (f.visible[v] && !a.visible[v]) ++hidden, hidden_far += (face()(static_cast<Eigen::Index>(3 * v)) - mid_x) * away > 0;
    }
    WARN("yaw 40 target: " << hidden << " of " << visible_front << " frontally visible vertices hidden, "
                           << hidden_far << " of them on the far half");
    CHECK(hidden > 10);
    CHECK(hidden_far >= 0.9 * hidden);
    CHECK(cv::countNonZero(a.coverage & ~turned_img.mask) < 0.002 * cv::countNonZero(turned_img.mask));
    CHECK(psnr(a.image, turned_img.image, a.coverage & turned_img.mask) >= 30);
  }
  SECTION("source turned 40 degrees, target frontal: the far cheek stays uncovered, the rest is right") {
    const AlignedFrame a = align_frame(topo, face(), turned, turned_img.image, frontal, kSize);
    const double covered = cv::countNonZero(a.coverage) / static_cast<double>(cv::countNonZero(front_img.mask));
    const double db = psnr(a.image, front_img.image, a.coverage & front_img.mask);
    WARN("yaw 40 source into frontal target: " << 100 * covered << " % covered, PSNR " << db << " dB");
    CHECK(covered < 0.95);
    CHECK(covered > 0.5);
    CHECK(db >= 30);
  }
}

TEST_CASE("cover scale: 1 for the same face, the extent ratio for a scaled one, applied about the centroid") {
  const Topology& topo = test::face_model().topology();
  const Eigen::VectorXf& f = face();
  CHECK(cover_scale(topo, f, f) == Approx(1.0).epsilon(1e-9));
  const Eigen::Map<const Eigen::Matrix3Xf> X(f.data(), 3, f.size() / 3);
  const Eigen::Vector3f c = X.rowwise().mean();
  Eigen::VectorXf big = f;
  Eigen::Map<Eigen::Matrix3Xf>(big.data(), 3, big.size() / 3) = ((X.colwise() - c) * 1.2f).colwise() + (c + Eigen::Vector3f(1, 2, 3));
  CHECK(cover_scale(topo, f, big) == Approx(1.2).epsilon(1e-5));
  CHECK(cover_scale(topo, big, f) == Approx(1 / 1.2).epsilon(1e-5));
  // Another identity: a plausible, not-unit scale.
  const Eigen::VectorXf other = test::face_model().face(test::face_model().named_weights("id7", "neutral", "rest"));
  const double k = cover_scale(topo, f, other);
  WARN("cover scale id2 -> id7: " << k);
  CHECK((k > 0.7 && k < 1.4));

  const Pose p = pose(10, 0, 0, 10, {320, 200});
  const Drawn src = draw(topo, f, p);
  AlignOptions o;
  o.cover_scale = 1.2;
  const AlignedFrame a1 = align_frame(topo, f, p, src.image, p, kSize), a2 = align_frame(topo, f, p, src.image, p, kSize, o);
  const Eigen::Vector2f m1 = a1.target_xy.rowwise().mean(), m2 = a2.target_xy.rowwise().mean();
  CHECK((m1 - m2).norm() < 0.5f);  // the projected centroid stays put (orthographic: centroid maps to centroid)
  CHECK(((a2.target_xy.colwise() - m2).norm() / (a1.target_xy.colwise() - m1).norm()) == Approx(1.2).epsilon(1e-4));
  const double area = cv::countNonZero(a2.coverage) / static_cast<double>(cv::countNonZero(a1.coverage));
  CHECK(area == Approx(1.44).epsilon(0.03));
}

TEST_CASE("align_frame rejects inputs that do not fit") {
  const Topology& topo = test::face_model().topology();
  const cv::Mat img(100, 100, CV_8UC3, cv::Scalar::all(0));
  const Pose p = Pose::frontal(5, {50, 50});
  CHECK_THROWS_WITH(align_frame(topo, face().head(30), p, img, p, {100, 100}), Catch::StartsWith("align: source face"));
  CHECK_THROWS_AS(align_frame(topo, face(), p, cv::Mat(), p, {100, 100}), Error);
  CHECK_THROWS_AS(align_frame(topo, face(), p, cv::Mat(100, 100, CV_8U), p, {100, 100}), Error);
  AlignOptions o;
  o.cover_scale = 0;
  CHECK_THROWS_AS(align_frame(topo, face(), p, img, p, {100, 100}, o), Error);
}

TEST_CASE("visible vertices: inside the frame only, a face half off the frame keeps the rest") {
  const Topology& topo = test::face_model().topology();
  const Pose p = pose(0, 0, 0, 14, {0, 170});  // the face's midline on the left edge
  const Drawn src = draw(topo, face(), pose(0, 0, 0, 14, {320, 170}));
  const AlignedFrame a = align_frame(topo, face(), pose(0, 0, 0, 14, {320, 170}), src.image, p, kSize);
  int in = 0, out = 0;
  for (Eigen::Index v = 0; v < a.target_xy.cols(); ++v) {
    const bool inside = a.target_xy(0, v) >= 0;
    if (!inside) CHECK_FALSE(a.visible[static_cast<size_t>(v)]);
    (inside ? in : out) += a.visible[static_cast<size_t>(v)];
  }
  CHECK(out == 0);
  CHECK(in > 150);
  const Drawn truth = draw(topo, face(), p);
  CHECK(psnr(a.image, truth.image, a.coverage & truth.mask) >= 30);
}

TEST_CASE("valid_source erodes only around the aligned box, with the whole frame's result, at the frame edges too") {
  std::mt19937 rng(3);
  int checked = 0, at_edge = 0;
  for (int n = 0; n < 40; ++n) {
    AlignedFrame a;
    a.coverage = cv::Mat::zeros(120, 160, CV_8U);
    std::uniform_int_distribution<int> x(-30, 150), y(-30, 110), side(5, 70);
    const cv::Rect frame(0, 0, 160, 120);
    a.box = cv::Rect(x(rng), y(rng), side(rng), side(rng)) & frame;
    if (a.box.empty()) continue;
    cv::Mat blob = a.coverage(a.box);
    cv::randu(blob, 0, 2);
    blob *= 255;  // holes inside, as a mouth or a hidden cheek leaves
    cv::rectangle(blob, cv::Rect(blob.cols / 4, blob.rows / 4, blob.cols / 2 + 1, blob.rows / 2 + 1), 255, cv::FILLED);
    for (const int margin : {1, 2, 4}) {
      cv::Mat whole;
      cv::erode(a.coverage, whole,
                cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * margin + 1, 2 * margin + 1)), cv::Point(-1, -1),
                1, cv::BORDER_CONSTANT, cv::Scalar(255));
      const cv::Mat mine = valid_source(a, margin);
      REQUIRE(mine.size() == whole.size());
      CHECK(cv::countNonZero(mine != whole) == 0);
      ++checked;
    }
    if (a.box.x == 0 || a.box.y == 0 || a.box.br().x == 160 || a.box.br().y == 120) ++at_edge;
    CHECK(cv::countNonZero(valid_source(a, 0) != a.coverage) == 0);
  }
  CHECK(checked >= 90);
  CHECK(at_edge >= 5);
}

TEST_CASE("a small hidden patch among visible vertices is shown, a large one, one at the mesh's edge or an undrawn one is not") {
  const Topology& topo = test::face_model().topology();
  const Pose frontal = pose(0, 0, 0, 16, {320, 150});
  const Drawn img = draw(topo, face(), frontal);
  AlignedFrame a = align_frame(topo, face(), frontal, img.image, frontal, kSize);
  // The mean face, frontal, has a few vertices just behind the surface of
  // its own: shown once, then nothing is left.
  const int own = show_folded_vertices(topo, a);
  WARN("folded vertices of the frontal mean face: " << own);
  CHECK(own <= 8);
  const size_t K = a.visible.size();
  std::vector<std::vector<size_t>> ring(K);  // neighbours from the triangles
  for (const auto& t : topo.triangles)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (i != j) ring[static_cast<size_t>(t[i])].push_back(static_cast<size_t>(t[j]));
  std::vector<uint8_t> on_edge(K, 0);
  for (int32_t v : topo.boundary_loop) on_edge[static_cast<size_t>(v)] = 1;
  // The vertices within `rings` edges of v.
  auto patch = [&](size_t v, int rings) {
    std::vector<size_t> out{v};
    for (int r = 0; r < rings; ++r)
      for (size_t i = 0, n = out.size(); i < n; ++i)
        for (size_t u : ring[out[i]])
          if (std::find(out.begin(), out.end(), u) == out.end()) out.push_back(u);
    return out;
  };
  // Patches whose rings (one more) are visible and off the mesh's edge.
  auto clear = [&](const std::vector<size_t>& p) {
    for (size_t v : p)
      if (!a.visible[v] || on_edge[v]) return false;
    return true;
  };
  const std::vector<uint8_t> before = a.visible;
  CHECK(show_folded_vertices(topo, a) == 0);  // nothing hidden by a fold: nothing changes
  CHECK(a.visible == before);
  auto hide = [&](const std::vector<size_t>& p) {
    for (size_t v : p) a.visible[v] = 0;
  };
  auto shown = [&](const std::vector<size_t>& p) {
    return std::count_if(p.begin(), p.end(), [&](size_t v) { return a.visible[v] != 0; });
  };
  // Two such vertices far enough apart for their patches not to touch.
  size_t one = K, two = K;
  for (size_t v = 0; v < K && two == K; ++v) {
    if (!clear(patch(v, 3))) continue;
    if (one == K) {
      one = v;
      continue;
    }
    const std::vector<size_t> near = patch(one, 4);
    if (std::find(near.begin(), near.end(), v) == near.end()) two = v;
  }
  REQUIRE(one < K);
  REQUIRE(two < K);
  const std::vector<size_t> fold = {one}, pair = {two, ring[two].front()};
  hide(fold);
  hide(pair);
  CHECK(show_folded_vertices(topo, a) == 3);  // a vertex folded under its ring, and two together
  CHECK(shown(fold) == 1);
  CHECK(shown(pair) == 2);
  // A patch of more than kMaxFoldVertices stays hidden: an area, not a fold.
  const std::vector<size_t> area = patch(one, 2);
  REQUIRE(area.size() > kMaxFoldVertices);
  hide(area);
  CHECK(show_folded_vertices(topo, a) == 0);
  CHECK(shown(area) == 0);
  a.visible = before;
  // One that reaches the mesh's edge stays hidden (the far side of a turned head).
  const size_t edge = static_cast<size_t>(topo.boundary_loop.front());
  const std::vector<size_t> at_edge = {edge, ring[edge].front()};
  hide(at_edge);
  CHECK(show_folded_vertices(topo, a) == 0);
  CHECK(shown(at_edge) == 0);
  a.visible = before;
  // Where its pixel was not drawn, it stays hidden.
  hide(fold);
  const auto e = static_cast<Eigen::Index>(one);
  cv::circle(a.coverage, cv::Point(static_cast<int>(std::lround(a.target_xy(0, e))), static_cast<int>(std::lround(a.target_xy(1, e)))), 2,
             cv::Scalar(0), cv::FILLED);
  CHECK(show_folded_vertices(topo, a) == 0);
  CHECK(shown(fold) == 0);
}

TEST_CASE("cracks between drawn pixels are drawn from their sides, a wider gap is not") {
  AlignedFrame a;
  a.image = cv::Mat::zeros(60, 120, CV_8UC3);
  a.coverage = cv::Mat::zeros(60, 120, CV_8U);
  a.box = cv::Rect(0, 0, 120, 60);
  // A drawn block, left half one colour and right half another, cut by a
  // 1 px and a 4 px crack and by a 9 px gap.
  const cv::Rect block(10, 10, 100, 40);
  a.image(cv::Rect(10, 10, 50, 40)).setTo(cv::Scalar(100, 120, 140));
  a.image(cv::Rect(60, 10, 50, 40)).setTo(cv::Scalar(40, 60, 80));
  a.coverage(block).setTo(255);
  const cv::Rect hair(30, 10, 1, 40), crack(58, 10, 4, 40), gap(90, 10, 9, 40);
  for (const cv::Rect& r : {hair, crack, gap}) {
    a.coverage(r).setTo(0);
    a.image(r).setTo(cv::Scalar(0, 0, 0));
  }
  const int64_t filled = fill_cracks(a, kCrackPx);
  CHECK(filled == hair.area() + crack.area());
  CHECK(cv::countNonZero(a.coverage(hair)) == hair.area());
  CHECK(cv::countNonZero(a.coverage(crack)) == crack.area());
  CHECK(cv::countNonZero(a.coverage(gap)) == 0);
  CHECK(cv::countNonZero(a.coverage) == block.area() - gap.area());
  // A hairline inside one colour takes that colour; the crack between the
  // two halves takes colours between them.
  const cv::Vec3b h = a.image.at<cv::Vec3b>(30, 30);
  CHECK(h == cv::Vec3b(100, 120, 140));
  for (int x = crack.x; x < crack.br().x; ++x) {
    const cv::Vec3b c = a.image.at<cv::Vec3b>(30, x);
    CHECK(c[0] >= 40);
    CHECK(c[0] <= 100);
  }
  CHECK(fill_cracks(a, kCrackPx) == 0);  // nothing left to fill
  // The outline's corners are not cracks: a drawn square gains nothing.
  AlignedFrame square;
  square.coverage = cv::Mat::zeros(40, 40, CV_8U);
  square.image = cv::Mat::zeros(40, 40, CV_8UC3);
  square.coverage(cv::Rect(10, 10, 20, 20)).setTo(255);
  CHECK(fill_cracks(square, kCrackPx) == 0);
}

TEST_CASE("a mesh field shows the front where a triangle turned the other way overlaps it") {
  // Two triangles of the face's winding side by side, and a third turned
  // the other way folded back over the first, listed last.
  Eigen::Matrix2Xf xy(2, 6);
  xy << 10, 60, 10, 60, 110, 40,  //
      10, 10, 60, 60, 10, 30;
  const std::vector<std::array<int32_t, 3>> triangles = {{0, 1, 2}, {1, 3, 2}, {1, 4, 3}, {0, 2, 5}};
  const std::vector<cv::Vec3f> values = {{1, 1, 1}, {1, 1, 1}, {1, 1, 1}, {1, 1, 1}, {1, 1, 1}, {9, 9, 9}};
  double winding[4];
  for (int t = 0; t < 4; ++t) {
    const auto& tr = triangles[static_cast<size_t>(t)];
    const Eigen::Vector2f a = xy.col(tr[0]), b = xy.col(tr[1]), c = xy.col(tr[2]);
    winding[t] = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
  }
  REQUIRE(winding[0] * winding[1] > 0);
  REQUIRE(winding[0] * winding[2] > 0);
  REQUIRE(winding[0] * winding[3] < 0);  // the fold
  const MeshField f = interpolate_on_mesh(triangles, xy, values, cv::Size(200, 100));
  // A pixel inside the first triangle and the folded one: the front's value.
  const cv::Point p(20, 30);
  REQUIRE(f.drawn.at<uint8_t>(p - f.box.tl()) == 255);
  CHECK(f.values.at<cv::Vec3f>(p - f.box.tl())[0] == Approx(1.0f));
  // Where only the folded triangle lies, its own value shows (nothing in front).
  const MeshField g = interpolate_on_mesh({{0, 2, 5}}, xy, values, cv::Size(200, 100));
  CHECK(g.values.at<cv::Vec3f>(p - g.box.tl())[0] > 2.0f);
}
