// The colour stage: robust samples, the gain field on the skin, its temporal
// smoothing, and the hue-keeping application (colour.h).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "pipeline/align/align.h"
#include "pipeline/common/lab_tables.h"
#include "pipeline/colour/colour.h"
#include "pipeline/common/error.h"
#include "tests/blend/blend_test_util.h"

using namespace facebooth;

namespace {

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}

// The mean face, frontal, its height 60 % of the frame (the blend tests' mesh).
Eigen::Matrix2Xf frontal(cv::Size size) { return fbblend::frontal_mesh(model(), size); }

double luma_of(const cv::Vec3f& c) { return 0.114 * c[0] + 0.587 * c[1] + 0.299 * c[2]; }

VertexColours constant(size_t k, cv::Vec3f c) {
  VertexColours v;
  v.colour.assign(k, c);
  v.valid.assign(k, 1);
  return v;
}

}  // namespace

TEST_CASE("colour: the robust sample is the patch median, ignoring a specular spot and uncovered pixels") {
  cv::Mat img(50, 50, CV_8UC3, cv::Scalar(60, 90, 150));
  img(cv::Rect(23, 23, 3, 3)).setTo(cv::Scalar(255, 255, 255));  // 9 of 49 pixels: a highlight
  cv::Mat cover(50, 50, CV_8U, cv::Scalar(255));
  Eigen::Matrix2Xf xy(2, 3);
  xy << 24, 10, 45, 24, 10, 45;
  cover(cv::Rect(0, 0, 11, 50)).setTo(0);  // vertex 1's patch: only 3 of 7 columns covered
  img(cv::Rect(0, 0, 11, 50)).setTo(cv::Scalar(0, 0, 0));
  const VertexColours c = robust_vertex_colours(img, cover, xy, {}, 3);
  REQUIRE(c.valid[0] == 1);
  CHECK(c.colour[0] == cv::Vec3f(60, 90, 150));
  CHECK(c.valid[1] == 0);  // under half the patch covered
  REQUIRE(c.valid[2] == 1);
  CHECK(c.colour[2] == cv::Vec3f(60, 90, 150));
  // A plain mean would have been pulled 15 % of the way to white.
  const VertexColours all = robust_vertex_colours(img, cv::Mat(), xy, {1, 0, 0}, 3);
  CHECK(all.valid[1] == 0);  // not wanted
  CHECK_THROWS_AS(robust_vertex_colours(img, cv::Mat(10, 10, CV_8U), xy, {}, 3), Error);
}

TEST_CASE("colour: skin vertices leave out the eyes, brows, lips, nostrils, fan centres and the boundary") {
  const FaceModel& m = model();
  const std::vector<uint8_t> skin = skin_vertices(m);
  const Topology& t = m.topology();
  int n = 0;
  for (uint8_t s : skin) n += s;
  CHECK(n > m.vertex_count() / 3);
  CHECK(n < m.vertex_count() * 9 / 10);
  for (int l : {37, 44, 19, 24, 51, 57, 62, 66, 33}) CHECK(skin[static_cast<size_t>(t.landmarks[static_cast<size_t>(l)])] == 0);
  for (int32_t v : t.hole_centres) CHECK(skin[static_cast<size_t>(v)] == 0);
  for (int32_t v : t.boundary_loop) CHECK(skin[static_cast<size_t>(v)] == 0);
  // Cheeks and forehead are skin: the vertex midway between the eye corner and the jaw.
  const Eigen::VectorXf f = m.face(m.mean());
  const Eigen::Vector2f cheek = 0.5f * (f.segment<2>(3 * t.landmarks[36]) + f.segment<2>(3 * t.landmarks[3]));
  int best = 0;
  float bd = 1e30f;
  for (int v = 0; v < m.vertex_count(); ++v)
    if (const float d = (f.segment<2>(3 * v) - cheek).norm(); d < bd) bd = d, best = v;
  CHECK(skin[static_cast<size_t>(best)] == 1);
}

TEST_CASE("colour: the transfer recovers a tone change and a side light, ignores outliers and features, keeps grey grey") {
  const FaceModel& m = model();
  const size_t k = static_cast<size_t>(m.vertex_count());
  const Eigen::Matrix2Xf xy = frontal({640, 480});
  const std::vector<uint8_t> skin = skin_vertices(m);
  // Source skin (60, 90, 150); the target's skin is another tone, (0.8, 1.0,
  // 1.15) per channel, lit from the left: × (1 + 0.3 (x − 320) / 150).
  VertexColours s = constant(k, cv::Vec3f(60, 90, 150)), t = s;
  auto truth = [&](size_t v) {
    const float light = 1.0f + 0.3f * (xy(0, static_cast<Eigen::Index>(v)) - 320.0f) / 150.0f;
    return cv::Vec3f(0.8f, 1.0f, 1.15f) * light;
  };
  for (size_t v = 0; v < k; ++v)
    for (int c = 0; c < 3; ++c) t.colour[v][c] = (s.colour[v][c] + 4) * truth(v)[c] - 4;
  // Outliers on the skin (hair, a highlight) and dark brows and lips (identity, not light).
  size_t outliers = 0;
  for (size_t v = 0; v < k; v += 17)
    if (skin[v]) t.colour[v] = cv::Vec3f(250, 250, 250), ++outliers;
  REQUIRE(outliers >= 5);
  const Topology& topo = m.topology();
  for (int l = 17; l <= 26; ++l) t.colour[static_cast<size_t>(topo.landmarks[static_cast<size_t>(l)])] = cv::Vec3f(20, 25, 30);
  const GainField g = gain_field(topo, s, t, skin);
  REQUIRE(g.valid);
  const std::vector<cv::Vec3f> moved = apply_gain(s.colour, g);
  double worst = 0, sum = 0;
  int checked = 0;
  for (size_t v = 0; v < k; ++v) {
    if (!skin[v] || t.colour[v] == cv::Vec3f(250, 250, 250)) continue;
    const double e = cv::norm(moved[v] - t.colour[v]) / std::sqrt(3.0);  // RMS over the channels, 8-bit levels
    worst = std::max(worst, e);
    sum += e;
    ++checked;
  }
  INFO("transferred source vs target skin, RMS levels: mean " << sum / checked << ", worst " << worst);
  CHECK(checked > 100);
  CHECK(sum / checked < 4.0);  // the outliers notwithstanding
  CHECK(worst < 16.0);         // the light's ±30 % ramp is flattened a little at the skin's edge
  // At the brows the brightness gain is the light there, not the dark brow (≈ 0.2).
  for (int l = 17; l <= 26; ++l) {
    const size_t v = static_cast<size_t>(topo.landmarks[static_cast<size_t>(l)]);
    const cv::Vec3f clean = (s.colour[v] + cv::Vec3f(4, 4, 4)).mul(truth(v)) - cv::Vec3f(4, 4, 4);
    CHECK(g.gain[v][0] > 0.8 * (luma_of(clean) + 4) / (luma_of(s.colour[v]) + 4));
  }
  // Grey stays grey: an eye white (200, 200, 200) under this warm skin
  // transfer keeps a chroma under 2 Lab units; a per-channel gain of the skin's
  // (0.8, 1.0, 1.15) would give it about 10.
  std::vector<cv::Vec3f> white(k, cv::Vec3f(150, 150, 150));
  const std::vector<cv::Vec3f> w2 = apply_gain(white, g);
  cv::Mat lab(1, 1, CV_32FC3, cv::Scalar(w2[0][0] / 255, w2[0][1] / 255, w2[0][2] / 255));
  prepare_lab_tables();  // OpenCV's tables outside leak checking (lab_tables.h)
  cv::cvtColor(lab, lab, cv::COLOR_BGR2Lab);
  const cv::Vec3f wl = lab.at<cv::Vec3f>(0, 0);
  INFO("grey after the transfer: Lab " << wl[0] << " " << wl[1] << " " << wl[2]);
  CHECK(std::hypot(wl[1], wl[2]) < 2.0);
  // Too few skin samples: no field.
  VertexColours few = s;
  std::fill(few.valid.begin(), few.valid.end(), 0);
  CHECK_FALSE(gain_field(topo, few, t, skin).valid);
}

TEST_CASE("colour: gains are smoothed per vertex in time, invalid frames filled from their neighbours") {
  std::vector<GainField> f(21);
  for (size_t i = 0; i < f.size(); ++i) {
    f[i].gain.assign(4, i % 2 ? cv::Vec3f(1.25f, 1.25f, 1.25f) : cv::Vec3f(0.8f, 0.8f, 0.8f));
    f[i].valid = i != 10;
  }
  smooth_gains_in_time(f, 3);
  for (size_t i = 3; i < 18; ++i) {
    REQUIRE(f[i].valid);
    // Near the geometric mean of 1.25 and 0.8 (1): the ±22 % alternation shrinks to under ±5 %.
    CHECK(std::abs(std::log(f[i].gain[2][0])) < 0.05);
  }
}

TEST_CASE("colour: smoothing in time is the window's weighted mean of log-gains, exactly, long clips and short") {
  // The direct sum (each frame's window read afresh), against which the
  // kept-logs ring must agree to the bit: at σ = 15 the window is 91 frames,
  // so 200 frames wrap the ring twice; 30 frames are fewer than one window.
  auto direct = [](const std::vector<GainField>& fields, double sigma) {
    const int reach = static_cast<int>(std::ceil(3 * sigma));
    std::vector<GainField> out(fields.size());
    for (size_t t = 0; t < fields.size(); ++t) {
      const size_t k = fields[0].gain.size();
      std::vector<double> sum(3 * k, 0.0);
      double wsum = 0;
      for (int d = -reach; d <= reach; ++d) {
        const long u = static_cast<long>(t) + d;
        if (u < 0 || u >= static_cast<long>(fields.size()) || !fields[static_cast<size_t>(u)].valid) continue;
        const double w = std::exp(-0.5 * d * d / (sigma * sigma));
        for (size_t i = 0; i < 3 * k; ++i)
          sum[i] += w * std::log(static_cast<double>(fields[static_cast<size_t>(u)].gain[i / 3][static_cast<int>(i % 3)]));
        wsum += w;
      }
      out[t].gain.assign(k, cv::Vec3f(1, 1, 1));
      out[t].valid = wsum > 0;
      for (size_t i = 0; wsum > 0 && i < 3 * k; ++i)
        out[t].gain[i / 3][static_cast<int>(i % 3)] = static_cast<float>(std::exp(sum[i] / wsum));
    }
    return out;
  };
  for (const size_t n : {size_t{200}, size_t{30}}) {
    cv::RNG rng(static_cast<uint64_t>(n));
    std::vector<GainField> f(n);
    for (size_t i = 0; i < n; ++i) {
      f[i].gain.resize(7);
      for (auto& g : f[i].gain) g = cv::Vec3f(rng.uniform(0.5f, 2.0f), rng.uniform(0.5f, 2.0f), rng.uniform(0.5f, 2.0f));
      f[i].valid = i % 13 != 5 && !(i >= 100 && i < 104);  // lone invalid frames and a run
    }
    const std::vector<GainField> want = direct(f, 15);
    smooth_gains_in_time(f, 15);
    size_t differ = 0, compared = 0;
    for (size_t i = 0; i < n; ++i) {
      REQUIRE(f[i].valid == want[i].valid);
      for (size_t v = 0; v < 7; ++v, ++compared) differ += f[i].gain[v] != want[i].gain[v];
    }
    INFO(n << " frames: " << differ << " of " << compared << " smoothed gains differ from the direct sum");
    CHECK(compared == 7 * n);
    CHECK(differ == 0);
  }
}

TEST_CASE("colour: a GainSolver reused frame after frame gives gain_field's field, bit for bit") {
  const FaceModel& m = model();
  const size_t k = static_cast<size_t>(m.vertex_count());
  const Topology& topo = m.topology();
  const std::vector<uint8_t> skin = skin_vertices(m);
  GainSolver solve(topo, k);
  cv::RNG rng(7);
  int valid = 0;
  for (int frame = 0; frame < 4; ++frame) {
    // A different light and a different scatter of outliers every frame, so
    // each fit reweights differently through the one analysed pattern.
    VertexColours s = constant(k, cv::Vec3f(60, 90, 150)), t = s;
    for (size_t v = 0; v < k; ++v) {
      const float light = rng.uniform(0.7f, 1.4f);
      t.colour[v] = cv::Vec3f(50 * light, 80 * light, 160 * light);
      if (rng.uniform(0, 20) == 0) t.colour[v] = cv::Vec3f(250, 250, 250);
      s.valid[v] = rng.uniform(0, 10) != 0;
    }
    const GainField once = gain_field(topo, s, t, skin);
    const GainField reused = solve(s, t, skin);
    REQUIRE(once.valid == reused.valid);
    valid += once.valid;
    CHECK(once.chroma == reused.chroma);
    size_t differ = 0;
    for (size_t v = 0; v < k; ++v) differ += once.gain[v] != reused.gain[v];
    INFO("frame " << frame);
    CHECK(differ == 0);
  }
  CHECK(valid == 4);
  VertexColours short_one = constant(k - 1, cv::Vec3f(1, 1, 1));
  CHECK_THROWS_AS(solve(short_one, short_one, std::vector<uint8_t>(k - 1, 1)), Error);
}

TEST_CASE("colour: applying a gain keeps the hue where a channel would pass 255, leaves uncovered pixels") {
  const FaceModel& m = model();
  const cv::Size size(640, 480);
  const Eigen::Matrix2Xf xy = frontal(size);
  GainField gain;
  gain.gain.assign(static_cast<size_t>(m.vertex_count()), cv::Vec3f(2.0f, 2.0f, 2.0f));
  cv::Mat img(size, CV_8UC3, cv::Scalar(50, 100, 200));
  cv::Mat cover(size, CV_8U, cv::Scalar(255));
  cover(cv::Rect(310, 230, 20, 20)).setTo(0);
  cv::Mat out = img.clone();
  apply_gain_in_place(out, cover, m.topology(), xy, gain);
  CHECK(img.at<cv::Vec3b>(200, 320) == cv::Vec3b(50, 100, 200));  // the clone took it, not the original
  const cv::Vec3b in_face = out.at<cv::Vec3b>(200, 320), hole = out.at<cv::Vec3b>(240, 320),
                  outside = out.at<cv::Vec3b>(5, 5);
  // 2 × (50, 100, 200) = (100, 200, 400): red rolled off to f(400) = 253.0
  // (t = 176/286, c = 31/255), all three scaled alike → (63.3, 126.5, 253.0), hue kept.
  CHECK(std::abs(in_face[2] - 253) <= 1);
  CHECK(std::abs(in_face[0] - 63) <= 1);
  CHECK(std::abs(in_face[1] - 127) <= 1);
  CHECK(hole == cv::Vec3b(50, 100, 200));     // not covered: untouched
  CHECK(outside == cv::Vec3b(50, 100, 200));  // off the mesh: untouched
  GainField one;
  one.gain = {{2, 2, 2}};
  const std::vector<cv::Vec3f> v = apply_gain(std::vector<cv::Vec3f>{{50, 100, 200}}, one);
  CHECK(v[0][2] == Approx(253.0).margin(0.1));
  CHECK(v[0][0] == Approx(63.25).margin(0.05));
  // A gain of exactly 1 changes nothing, highlights included (a same-person replay).
  GainField unit;
  unit.gain = {{1, 1, 1}};
  const std::vector<cv::Vec3f> same = apply_gain(std::vector<cv::Vec3f>{{240, 250, 255}}, unit);
  CHECK(same[0] == cv::Vec3f(240, 250, 255));
  // Below the knee (224) the gain is exact.
  const std::vector<cv::Vec3f> low = apply_gain(std::vector<cv::Vec3f>{{50, 60, 100}}, one);
  CHECK(low[0][2] == Approx(200));
  CHECK(low[0][0] == Approx(100));
  CHECK(parse_colour_mode("auto") == ColourMode::Auto);
  CHECK(parse_colour_mode("off") == ColourMode::Off);
  CHECK_THROWS_AS(parse_colour_mode("on"), Error);
}

TEST_CASE("colour: skin_like keeps side-lit skin, rejects hair, background and unsampled vertices") {
  const FaceModel& m = model();
  const std::vector<uint8_t> skin = skin_vertices(m);
  const Eigen::Matrix2Xf xy = frontal(cv::Size(640, 480));
  const size_t k = skin.size();
  VertexColours c;
  c.colour.resize(k);
  c.valid.assign(k, 1);
  for (size_t v = 0; v < k; ++v) {  // a light from the right: 0.65 … 1.0 across the face
    const float light = std::clamp(0.65f + 0.35f * (xy(0, static_cast<Eigen::Index>(v)) - 200.0f) / 240.0f, 0.65f, 1.0f);
    c.colour[v] = cv::Vec3f(150, 170, 220) * light;
  }
  std::vector<size_t> hair, blue, shade;
  for (size_t v = 0; v < k; ++v) {
    if (v % 11 == 0) hair.push_back(v);
    else if (v % 13 == 0) blue.push_back(v);
    else if (xy(0, static_cast<Eigen::Index>(v)) < 240) shade.push_back(v);
  }
  for (size_t v : hair) c.colour[v] = cv::Vec3f(40, 38, 45);     // dark hair
  for (size_t v : blue) c.colour[v] = cv::Vec3f(200, 140, 90);   // a blue background, as bright as the skin
  c.valid[5] = 0;
  const std::vector<uint8_t> s = skin_like(c, skin);
  int hair_in = 0, blue_in = 0, shade_out = 0;
  for (size_t v : hair) hair_in += s[v];
  for (size_t v : blue) blue_in += s[v];
  for (size_t v : shade) shade_out += !s[v];
  INFO(hair.size() << " hair, " << blue.size() << " background, " << shade.size() << " shaded skin vertices");
  REQUIRE(shade.size() > 20);
  CHECK(hair_in == 0);
  CHECK(blue_in == 0);
  CHECK(shade_out == 0);
  CHECK(s[5] == 0);
  // Too few valid skin vertices to judge: nothing looks like skin.
  c.valid.assign(k, 0);
  for (size_t v = 0, n = 0; v < k && n < 11; ++v)
    if (skin[v]) c.valid[v] = 1, ++n;
  const std::vector<uint8_t> none = skin_like(c, skin);
  CHECK(std::count(none.begin(), none.end(), 1) == 0);
  CHECK_THROWS_AS(skin_like(c, std::vector<uint8_t>(3, 1)), Error);
}
