// The temporal seam on the default face model (495 vertices): a generated
// sequence whose aligned source differs from the target strongly in the
// face's middle (another identity), little in the outer ring, and carries a
// dark bar across the forehead. Numbers everywhere.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include <opencv2/imgproc.hpp>

#include "pipeline/colour/colour.h"
#include "pipeline/common/error.h"
#include "pipeline/seam/seam.h"
#include "seam_test_util.h"

using namespace facebooth;
using namespace facebooth::test;

TEST_CASE("the default model's face scene: core inside, bar across the forehead to the mask's edge") {
  const FaceScene& s = face_scene();
  INFO("vertices " << s.xy.cols() << ", core " << s.core.size() << ", bar " << s.bar.size()
                   << ", boundary " << s.topo.boundary_loop.size());
  CHECK(s.xy.cols() >= 468);
  CHECK(s.core.size() >= 40);
  CHECK(s.bar.size() >= 15);
  // The bar reaches vertices next to the boundary loop on both sides, so the
  // mask boundary itself crosses it, and never touches the core.
  const std::set<int32_t> loop(s.topo.boundary_loop.begin(), s.topo.boundary_loop.end());
  const std::set<int32_t> core(s.core.begin(), s.core.end()), bar(s.bar.begin(), s.bar.end());
  int left = 0, right = 0;
  for (const auto& e : mesh_edges(s.topo)) {
    for (int k = 0; k < 2; ++k)
      if (bar.count(e[k]) && loop.count(e[1 - k])) (s.P(0, e[k]) < 0 ? left : right)++;
    CHECK(!(bar.count(e[0]) && core.count(e[1])));
    CHECK(!(bar.count(e[1]) && core.count(e[0])));
  }
  CHECK(left >= 1);
  CHECK(right >= 1);
}

TEST_CASE("the seam avoids the dark bar and beats the mask boundary on colour difference") {
  const FaceScene& s = face_scene();
  const SeamProblem p = face_problem(s, 60, true, 1);
  const SeamLabels seam = solve_seam(p);
  const SeamLabels mask = mask_seam(p);
  const std::set<int32_t> bar(s.bar.begin(), s.bar.end());
  int touching = 0, bar_source = 0;
  for (size_t t = 0; t < p.source.size(); ++t) {
    for (const auto& e : p.edges)
      if (seam.source[t][e[0]] != seam.source[t][e[1]] && (bar.count(e[0]) || bar.count(e[1]))) ++touching;
    for (int32_t v : s.bar) bar_source += seam.source[t][v];
  }
  const double d_seam = seam_colour_difference(p, seam), d_mask = seam_colour_difference(p, mask);
  INFO("cut edges touching the bar " << touching << ", bar vertex-frames labelled source " << bar_source
       << "; seam colour difference: optimal " << d_seam << ", mask " << d_mask << "; cut cost optimal "
       << seam.cut_cost << ", mask " << mask.cut_cost << ", lambda " << seam.lambda);
  CHECK(touching == 0);
  CHECK(bar_source == 0);  // the bar runs to the mask's edge, so the seam passes below it: all target
  CHECK(d_seam <= 0.5 * d_mask);
  CHECK(seam.cut_cost < mask.cut_cost);
  // Without the bar the seam is free to run through the forehead.
  const SeamLabels plain = solve_seam(face_problem(s, 60, false, 1));
  int plain_bar_source = 0;
  for (const auto& f : plain.source)
    for (int32_t v : s.bar) plain_bar_source += f[v];
  INFO("without the bar, bar vertex-frames labelled source: " << plain_bar_source << " of " << 60 * s.bar.size());
  CHECK(plain_bar_source > 0);
}

TEST_CASE("temporal edges hold the seam still: label change rate <= 1 % and below the per-frame seam's") {
  const FaceScene& s = face_scene();
  for (bool with_bar : {true, false}) {
    SeamProblem p = face_problem(s, 60, with_bar, 5);
    const SeamLabels temporal = solve_seam(p);
    p.temporal = false;
    const SeamLabels per_frame = solve_seam(p);
    const double r_t = label_change_rate(p, temporal), r_f = label_change_rate(p, per_frame);
    INFO("bar " << with_bar << ": label change rate temporal " << 100 * r_t << " %, per-frame " << 100 * r_f
                << " %; colour difference temporal " << seam_colour_difference(p, temporal) << ", per-frame "
                << seam_colour_difference(p, per_frame) << "; lambda " << temporal.lambda);
    CHECK(r_t <= 0.01);
    CHECK(r_t < r_f);
    CHECK(per_frame.lambda == 0);
  }
}

TEST_CASE("lambda is the ratio of the sums of spatial and temporal weights, hard labels always hold") {
  const FaceScene& s = face_scene();
  SeamProblem p = face_problem(s, 30, true, 9);
  // Some of the right cheek turns away in frames 10–19: inactive there, so target.
  for (int t = 10; t < 20; ++t)
    for (Eigen::Index i = 0; i < s.P.cols(); ++i)
      if (s.P(0, i) > 0.6f * s.P.row(0).maxCoeff()) p.active[t][i] = 0;
  double ws = 0, wt = 0;
  auto d = [](const cv::Vec3f& a, const cv::Vec3f& b) { return double(cv::norm(cv::Vec3d(a) - cv::Vec3d(b))); };
  for (size_t t = 0; t < p.source.size(); ++t)
    for (const auto& e : p.edges)
      if (p.active[t][e[0]] || p.active[t][e[1]])
        ws += d(p.source[t][e[0]], p.target[t][e[0]]) + d(p.source[t][e[1]], p.target[t][e[1]]);
  for (size_t t = 0; t + 1 < p.source.size(); ++t)
    for (int i = 0; i < p.vertex_count; ++i)
      if (p.active[t][i] && p.active[t + 1][i])
        wt += 1 / (d(p.source[t][i], p.source[t + 1][i]) + p.epsilon) +
              1 / (d(p.target[t][i], p.target[t + 1][i]) + p.epsilon);
  const SeamLabels l = solve_seam(p);
  INFO("sum W_s " << ws << ", sum W_t " << wt << ", lambda " << l.lambda);
  CHECK(std::abs(l.lambda - ws / wt) <= 1e-9 * l.lambda);
  int violations = 0, hidden_source = 0;
  for (size_t t = 0; t < p.source.size(); ++t) {
    for (int32_t v : s.topo.boundary_loop) violations += l.source[t][v] != 0;
    for (int32_t v : s.core) violations += p.active[t][v] && l.source[t][v] != 1;
    for (int i = 0; i < p.vertex_count; ++i) hidden_source += !p.active[t][i] && l.source[t][i];
  }
  CHECK(violations == 0);
  CHECK(hidden_source == 0);
  // A given λ is used as is, and a larger one never lets the seam move more.
  p.lambda = 4 * l.lambda;
  const SeamLabels stiff = solve_seam(p);
  CHECK(stiff.lambda == p.lambda);
  CHECK(label_change_rate(p, stiff) <= label_change_rate(p, l) + 1e-12);
}

TEST_CASE("seam loops of the face are closed and run between source and target") {
  const FaceScene& s = face_scene();
  const SeamProblem p = face_problem(s, 20, true, 3);
  const SeamLabels l = solve_seam(p);
  for (size_t t = 0; t < p.source.size(); ++t) {
    const LoopCheck c = check_loops(s.topo, l.source[t]);
    INFO("frame " << t << ": loops " << c.loops << ", loop edges " << c.loop_edges << " of " << c.boundary_edges
                  << " region boundary edges, bad " << c.bad);
    CHECK(c.loops >= 1);
    CHECK(c.bad == 0);
    CHECK(c.loop_edges == c.boundary_edges);
  }
}

TEST_CASE("seam_mask covers the projected source triangles") {
  const FaceScene& s = face_scene();
  const SeamProblem p = face_problem(s, 2, true, 4);
  const SeamLabels l = solve_seam(p);
  const cv::Size size(640, 640);
  const cv::Mat m = seam_mask(s.topo, s.xy, l.source[0], size);
  REQUIRE(m.type() == CV_8U);
  double area = 0, perimeter = 0, folded = 0;
  int centres_in = 0, full = 0, others_out = 0, others = 0;
  for (const auto& tri : s.topo.triangles) {
    const Eigen::Vector2f a = s.xy.col(tri[0]), b = s.xy.col(tri[1]), c = s.xy.col(tri[2]);
    const Eigen::Vector2f g = (a + b + c) / 3;
    const bool src = l.source[0][tri[0]] && l.source[0][tri[1]] && l.source[0][tri[2]];
    const bool in = m.at<uint8_t>(int(std::lround(g.y())), int(std::lround(g.x()))) == 255;
    if (src) {
      const double signed_area = 0.5 * ((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
      area += std::abs(signed_area);
      if (signed_area > 0) folded += signed_area;  // turned over in the image (the front faces are clockwise)
      ++full;
      centres_in += in;
    } else if (!l.source[0][tri[0]] && !l.source[0][tri[1]] && !l.source[0][tri[2]]) {
      ++others;
      others_out += !in;
    }
  }
  for (const auto& loop : seam_loops(s.topo, l.source[0]))
    for (size_t k = 0; k < loop.size(); ++k) perimeter += (s.xy.col(loop[k]) - s.xy.col(loop[(k + 1) % loop.size()])).norm();
  const double pixels = cv::countNonZero(m);
  INFO("mask pixels " << pixels << ", triangle area " << area << " px², region perimeter " << perimeter
                      << " px, folded " << folded << " px²; source triangles with the centre inside " << centres_in << "/" << full
                      << ", target triangles with the centre outside " << others_out << "/" << others);
  CHECK(area > 20000);
  // Rasterising adds up to about half a pixel along the outline; triangles that
  // fold over others in the projection count twice in the area but once in pixels.
  CHECK(pixels - area <= 0.6 * perimeter + 4);
  CHECK(area - pixels <= 2 * folded + 4);
  CHECK(centres_in == full);
  CHECK(others_out == others);
  const cv::Mat pic = draw_seam(cv::Mat(size, CV_8UC3, cv::Scalar(90, 90, 90)), s.topo, s.xy, p.active[0], l.source[0], s.core);
  CHECK(pic.size() == size);
  cv::Mat diff;
  cv::absdiff(pic, cv::Scalar(90, 90, 90), diff);
  cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
  CHECK(cv::countNonZero(diff) >= 0.9 * pixels);  // the region is tinted, outlines drawn
}

TEST_CASE("occluded_from_outside: hair reaching in from the edge is taken, a dark patch inside and the brows are not") {
  const FaceScene& s = face_scene();
  const FaceModel m = FaceModel::load(FaceModel::default_path());
  const std::vector<uint8_t> skin = skin_vertices(m);
  const size_t k = skin.size();
  const Topology& t = s.topo;
  auto at = [&](int32_t v) { return Eigen::Vector2f(s.P(0, v), s.P(1, v)); };  // model space, +y up
  const Eigen::Vector2f nose = at(t.landmarks[30]);
  const float iod = (at(t.landmarks[36]) - at(t.landmarks[45])).norm();
  const float side = 0.5f * (at(t.landmarks[0]).x() + at(t.landmarks[36]).x());
  std::vector<uint8_t> looks(k, 1);
  std::set<int32_t> hair, patch;
  for (int32_t v = 0; v < static_cast<int32_t>(k); ++v) {
    const Eigen::Vector2f p = at(v);
    // Hair down one side of the face (d10's): the skin outside the middle of
    // the eye corner and the face's edge, from the nose tip up.
    if (p.x() < side && p.y() > nose.y()) {
      looks[static_cast<size_t>(v)] = 0;
      if (skin[static_cast<size_t>(v)]) hair.insert(v);
    }
    // A dark patch on the right cheek (a mole, a shadow), well inside the face.
    if ((p - Eigen::Vector2f(nose.x() + 0.3f * iod, nose.y())).norm() < 0.08f * iod) patch.insert(v);
  }
  for (int32_t v : patch) looks[static_cast<size_t>(v)] = 0;
  for (int l = 17; l <= 26; ++l) looks[static_cast<size_t>(t.landmarks[static_cast<size_t>(l)])] = 0;  // dark brows
  const std::vector<uint8_t> over = occluded_from_outside(t, looks, skin);
  // The edges made once for many frames give the same flags.
  CHECK(occluded_from_outside(t, mesh_edges(t), looks, skin) == over);
  int hair_taken = 0, patch_taken = 0, brows_taken = 0;
  for (int32_t v : hair) hair_taken += over[static_cast<size_t>(v)];
  for (int32_t v : patch) patch_taken += over[static_cast<size_t>(v)];
  for (int l = 17; l <= 26; ++l) brows_taken += over[static_cast<size_t>(t.landmarks[static_cast<size_t>(l)])];
  int skin_taken = 0;
  for (size_t v = 0; v < k; ++v) skin_taken += over[v] && looks[v];
  INFO(hair.size() << " hair vertices (" << hair_taken << " taken), " << patch.size() << " in the patch");
  REQUIRE(hair.size() >= 5);
  REQUIRE(patch.size() >= 2);
  CHECK(hair_taken >= static_cast<int>(hair.size() * 8 / 10));
  CHECK(patch_taken == 0);
  CHECK(brows_taken == 0);
  CHECK(skin_taken == 0);
  // Hair across the whole forehead, down to dark brows, does not take the
  // brow zone: default_core (the brows lifted into the forehead) is never walked.
  std::vector<uint8_t> dark_brows = looks;
  const std::vector<int32_t> features = default_core(m);
  for (int32_t v : features) dark_brows[static_cast<size_t>(v)] = 0;
  const float brow_y = at(t.landmarks[19]).y();
  for (int32_t v = 0; v < static_cast<int32_t>(k); ++v)
    if (at(v).y() > brow_y) dark_brows[static_cast<size_t>(v)] = 0;
  const std::vector<uint8_t> guarded = occluded_from_outside(t, dark_brows, skin, features);
  int feature_taken = 0;
  for (int32_t v : features) feature_taken += guarded[static_cast<size_t>(v)];
  const std::vector<uint8_t> unguarded = occluded_from_outside(t, dark_brows, skin);
  int feature_taken_unguarded = 0;
  for (int32_t v : features) feature_taken_unguarded += unguarded[static_cast<size_t>(v)];
  CHECK(feature_taken == 0);
  CHECK(feature_taken_unguarded > 0);  // without the guard the flood runs on into the dark features
  // Nothing dark at the edge: nothing taken.
  const std::vector<uint8_t> clean = occluded_from_outside(t, std::vector<uint8_t>(k, 1), skin);
  CHECK(std::count(clean.begin(), clean.end(), 1) == 0);
  CHECK_THROWS_AS(occluded_from_outside(t, looks, std::vector<uint8_t>(3, 1)), Error);
}

TEST_CASE("majority_in_time: a one-frame blip is dropped, a lasting change kept, empty frames skipped") {
  // Vertex 0: set only in frame 3 (a blip). Vertex 1: set from frame 4 on. Frame 9 has no flags.
  std::vector<std::vector<uint8_t>> f(10, std::vector<uint8_t>(2, 0));
  f[3][0] = 1;
  for (size_t t = 4; t < 10; ++t) f[t][1] = 1;
  f[9].clear();
  majority_in_time(f, 2);
  for (size_t t = 0; t < 10; ++t) {
    if (t == 9) {
      CHECK(f[t].empty());
      continue;
    }
    REQUIRE(f[t].size() == 2);
    CHECK(f[t][0] == 0);
    // Frame 3 sees 2 set of 5 (frames 4, 5), frame 4 3 of 5; frame 8 counts 3 frames (9 has none), all set.
    CHECK(f[t][1] == (t >= 4 ? 1 : 0));
  }
}

TEST_CASE("target_feature_core: the landmarks' hull, brows lifted by brow_lift brow-to-eye distances, allowed only") {
  // A face in image coordinates (y down): brows on y = 80, eyes on y = 100
  // (brow-to-eye 20 px), nose x = 80, mouth around (80, 150).
  std::array<cv::Point2f, 68> lm{};
  for (int i = 0; i < 17; ++i) lm[static_cast<size_t>(i)] = {20.f + 7.5f * i, 120.f + 40.f * std::sin(0.196f * i)};
  for (int i = 0; i < 5; ++i) lm[static_cast<size_t>(17 + i)] = {30.f + 10.f * i, 80.f};
  for (int i = 0; i < 5; ++i) lm[static_cast<size_t>(22 + i)] = {90.f + 10.f * i, 80.f};
  for (int i = 0; i < 9; ++i) lm[static_cast<size_t>(27 + i)] = {80.f, 90.f + 5.f * i};
  for (int e = 0; e < 2; ++e)
    for (int i = 0; i < 6; ++i)
      lm[static_cast<size_t>(36 + 6 * e + i)] = {50.f + 60.f * e + 10.f * std::cos(1.047f * i),
                                                  100.f + 5.f * std::sin(1.047f * i)};
  for (int i = 0; i < 20; ++i)
    lm[static_cast<size_t>(48 + i)] = {80.f + 15.f * std::cos(0.314f * i), 150.f + 8.f * std::sin(0.314f * i)};
  // Vertices above the left brow (x = 50): 5, 15 and 25 px up; the nose tip;
  // a forbidden one on the mouth; one beside the jaw, outside the hull.
  Eigen::Matrix2Xf xy(2, 6);
  xy << 50, 50, 50, 80, 80, 5,  //
      75, 65, 55, 130, 150, 120;
  std::vector<uint8_t> allowed{1, 1, 1, 1, 0, 1};
  auto has = [](const std::vector<int32_t>& c, int32_t v) { return std::find(c.begin(), c.end(), v) != c.end(); };
  const std::vector<int32_t> half = target_feature_core(xy, allowed, lm);  // lifted 10 px: up to y = 70
  CHECK(has(half, 0));
  CHECK_FALSE(has(half, 1));
  CHECK_FALSE(has(half, 2));
  CHECK(has(half, 3));
  CHECK_FALSE(has(half, 4));  // inside, but not allowed
  CHECK_FALSE(has(half, 5));
  const std::vector<int32_t> one = target_feature_core(xy, allowed, lm, 1.0f);  // lifted 20 px: up to y = 60
  CHECK(has(one, 0));
  CHECK(has(one, 1));
  CHECK_FALSE(has(one, 2));
  CHECK(has(one, 3));
  CHECK_FALSE(has(one, 4));
  CHECK_FALSE(has(one, 5));
  CHECK(has(target_feature_core(xy, allowed, lm, 1.5f), 2));  // up to y = 50
  // More points for the hull (a brow top read from the pixels, brow_tops): up to y = 52.
  const std::vector<int32_t> more = target_feature_core(xy, allowed, lm, 0.5f, {{30, 52}, {70, 52}});
  CHECK(has(more, 2));
  CHECK_FALSE(has(more, 4));
  CHECK_FALSE(has(more, 5));
  CHECK_THROWS_AS(target_feature_core(xy, std::vector<uint8_t>(3, 1), lm), Error);
}

TEST_CASE("brow_tops: a raised brow's upper edge read from the pixels, the landmark kept without contrast or under hair") {
  // Landmarks as above (brows on y = 80, eyes on y = 100: brow-to-eye 20 px)
  // on skin (luminance ~170); the right brow drawn 20 px higher than its
  // landmarks say (y 55..65, as dlib under-reads a raised brow), the left one
  // where they are (y 76..84).
  std::array<cv::Point2f, 68> lm{};
  for (int i = 0; i < 5; ++i) lm[static_cast<size_t>(17 + i)] = {30.f + 10.f * i, 80.f};
  for (int i = 0; i < 5; ++i) lm[static_cast<size_t>(22 + i)] = {90.f + 10.f * i, 80.f};
  for (int e = 0; e < 2; ++e)
    for (int i = 0; i < 6; ++i)
      lm[static_cast<size_t>(36 + 6 * e + i)] = {50.f + 60.f * e + 10.f * std::cos(1.047f * i),
                                                  100.f + 5.f * std::sin(1.047f * i)};
  cv::Mat img(200, 160, CV_8UC3, cv::Scalar(150, 165, 200));
  cv::rectangle(img, cv::Point(25, 55), cv::Point(75, 65), cv::Scalar(40, 45, 60), cv::FILLED);
  cv::rectangle(img, cv::Point(85, 76), cv::Point(135, 84), cv::Scalar(40, 45, 60), cv::FILLED);
  for (int e = 0; e < 2; ++e)
    cv::ellipse(img, cv::Point(50 + 60 * e, 100), cv::Size(10, 5), 0, 0, 360, cv::Scalar(30, 30, 30), cv::FILLED);
  const std::array<cv::Point2f, 10> tops = brow_tops(img, lm);
  for (int b = 0; b < 5; ++b) {
    INFO("right brow point " << b << ": " << tops[static_cast<size_t>(b)]);
    CHECK(std::abs(tops[static_cast<size_t>(b)].y - 54.5f) <= 1.5f);
    // straight up: the eye is below
    CHECK(std::abs(tops[static_cast<size_t>(b)].x - lm[static_cast<size_t>(17 + b)].x) <= 0.5f);
  }
  for (int b = 5; b < 10; ++b) {
    INFO("left brow point " << b << ": " << tops[static_cast<size_t>(b)]);
    CHECK(std::abs(tops[static_cast<size_t>(b)].y - 75.5f) <= 1.5f);
  }
  // Hair over the temple above a brow: the dark never ends (or is far thicker
  // than a brow), so it is not read as a brow reaching into the hair.
  cv::Mat hair = img.clone();
  cv::rectangle(hair, cv::Point(25, 0), cv::Point(75, 65), cv::Scalar(40, 45, 60), cv::FILLED);
  const std::array<cv::Point2f, 10> under_hair = brow_tops(hair, lm);
  for (int b = 0; b < 5; ++b) CHECK(under_hair[static_cast<size_t>(b)] == lm[static_cast<size_t>(17 + b)]);
  for (int b = 5; b < 10; ++b) CHECK(std::abs(under_hair[static_cast<size_t>(b)].y - 75.5f) <= 1.5f);
  // No brow to see (plain skin): the landmarks themselves.
  const cv::Mat plain(200, 160, CV_8UC3, cv::Scalar(150, 165, 200));
  const std::array<cv::Point2f, 10> kept = brow_tops(plain, lm);
  for (int b = 0; b < 10; ++b) CHECK(kept[static_cast<size_t>(b)] == lm[static_cast<size_t>(17 + b)]);
  // A profile that would leave the frame: the landmark too.
  const std::array<cv::Point2f, 10> cropped = brow_tops(img(cv::Rect(0, 60, 160, 140)).clone(), [&] {
    std::array<cv::Point2f, 68> l = lm;
    for (auto& p : l) p.y -= 60;
    return l;
  }());
  CHECK(cropped[0] == cv::Point2f(lm[17].x, lm[17].y - 60));
  CHECK_THROWS_AS(brow_tops(cv::Mat(), lm), Error);
}
