// The face parse on drawn faces whose parts are known (synthetic_face.h):
// a grey fringe on pale skin, thin glasses rims, vertex labels, steadiness
// under motion, and the errors.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/parse/parse.h"
#include "synthetic_face.h"

using namespace facebooth;
using namespace facebooth::test;

namespace {

ParseModel model_of(const SyntheticOptions& o, bool mesh = true) {
  std::vector<FaceInput> faces;
  for (uint64_t seed : {11u, 12u, 13u}) {
    SyntheticOptions s = o;
    s.seed = seed;
    FaceInput in = synthetic_face(s).input;
    if (!mesh) in.xy.resize(2, 0);
    faces.push_back(in);
  }
  return build_parse_model(faces, mesh ? &synthetic_model().topology() : nullptr);
}

// Columns x0 … x1 of an image, CV_8U 255.
cv::Mat rect_of(cv::Size size, int x0, int x1) {
  cv::Mat m = cv::Mat::zeros(size, CV_8U);
  x0 = std::clamp(x0, 0, size.width);
  x1 = std::clamp(x1, x0, size.width);
  m(cv::Rect(x0, 0, x1 - x0, size.height)).setTo(255);
  return m;
}

}  // namespace

TEST_CASE("synthetic: a grey fringe on pale skin is hair, the clean forehead and cheeks are skin") {
  SyntheticOptions o;
  o.fringe = true;
  for (bool mesh : {true, false}) {
    const ParseModel m = model_of(o, mesh);
    REQUIRE(!m.hair.empty());
    CHECK(!m.glasses);
    SyntheticFace f = synthetic_face(o);
    if (!mesh) f.input.xy.resize(2, 0);
    const FaceParse p = parse_face(m, mesh ? &synthetic_model().topology() : nullptr, f.input);
    const double hair = part_fraction(p, f.fringe, {FacePart::Hair});
    const double skin = part_fraction(p, f.clean_skin, {FacePart::Skin});
    const double wrong = part_fraction(p, f.clean_skin, {FacePart::Hair, FacePart::Occluder, FacePart::FacialHair});
    std::printf("synthetic fringe (%s): fringe hair %.3f, clean skin %.3f (hair/occluder/facial hair %.4f)\n",
                mesh ? "mesh" : "landmarks only", hair, skin, wrong);
    CHECK(hair >= 0.9);
    CHECK(skin >= 0.97);
    CHECK(wrong <= 0.01);
  }
}

TEST_CASE("synthetic: skin_coloured: the clip's skin, shaded or not, is skin, its fringe's grey is not") {
  SyntheticOptions o;
  o.fringe = true;
  const ParseModel m = model_of(o);
  const SyntheticFace f = synthetic_face(o);
  auto median_of = [&](const cv::Mat& mask) {
    std::array<std::vector<uchar>, 3> ch;
    for (int y = 0; y < mask.rows; ++y)
      for (int x = 0; x < mask.cols; ++x)
        if (mask.at<uchar>(y, x))
          for (int c = 0; c < 3; ++c) ch[static_cast<size_t>(c)].push_back(f.input.image.at<cv::Vec3b>(y, x)[c]);
    cv::Vec3f out;
    for (int c = 0; c < 3; ++c) {
      auto& v = ch[static_cast<size_t>(c)];
      REQUIRE(!v.empty());
      std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
      out[c] = v[v.size() / 2];
    }
    return out;
  };
  const cv::Vec3f skin = median_of(f.clean_skin), fringe = median_of(f.fringe);
  std::printf("skin_coloured: skin %.0f %.0f %.0f, fringe %.0f %.0f %.0f\n", skin[0], skin[1], skin[2], fringe[0], fringe[1], fringe[2]);
  const std::vector<uint8_t> got = skin_coloured(m, {skin, skin * 0.8f, fringe});
  REQUIRE(got.size() == 3);
  CHECK(got[0] == 1);
  CHECK(got[1] == 1);  // in shadow
  CHECK(got[2] == 0);
  CHECK(skin_coloured(ParseModel{}, {fringe}) == std::vector<uint8_t>{1});
}

TEST_CASE("synthetic: brows raised 0.4 of an eye distance above their landmarks are brows, not hair") {
  // The landmarks lag a brow raised high; read as hair, a target's brow
  // came back over the new face as a second one.
  SyntheticOptions o;
  o.brow_lift = 0.4;
  for (double ppi : {32.0, 64.0}) {
    ParseOptions options;
    options.pixels_per_iod = ppi;
    std::vector<FaceInput> faces;
    for (uint64_t seed : {11u, 12u, 13u}) {
      SyntheticOptions s = o;
      s.seed = seed;
      faces.push_back(synthetic_face(s).input);
    }
    const ParseModel m = build_parse_model(faces, &synthetic_model().topology(), options);
    const SyntheticFace f = synthetic_face(o);
    const FaceParse p = parse_face(m, &synthetic_model().topology(), f.input, options);
    const double brows = part_fraction(p, f.brows, {FacePart::Brows});
    const double hair = part_fraction(p, f.brows, {FacePart::Hair});
    std::printf("synthetic brows raised 0.4 IOD (%.0f px/IOD): brows %.3f, hair %.3f\n", ppi, brows, hair);
    CHECK(brows >= 0.8);
    CHECK(hair <= 0.1);
  }
}

TEST_CASE("synthetic: drawn rims are glasses, the same face without them has no glasses pixel") {
  SyntheticOptions o;
  o.glasses = true;
  const ParseModel with = model_of(o);
  CHECK(with.glasses);
  const SyntheticFace f = synthetic_face(o);
  const FaceParse p = parse_face(with, &synthetic_model().topology(), f.input);
  // A rim pixel counts when a glasses label lies within 1 px (the rims are 2 px wide).
  cv::Mat glasses = p.labels == static_cast<int>(FacePart::Glasses), near;
  cv::dilate(glasses, near, cv::Mat());
  cv::Mat rims_hit = f.rims & near;
  const double rims = static_cast<double>(cv::countNonZero(rims_hit)) / cv::countNonZero(f.rims);
  const double skin = part_fraction(p, f.clean_skin, {FacePart::Skin});
  std::printf("synthetic glasses: score %.2f, rims labelled %.3f, clean skin %.3f\n", with.glasses_score, rims, skin);
  CHECK(rims >= 0.8);
  CHECK(skin >= 0.97);

  const ParseModel without = model_of(SyntheticOptions{});
  std::printf("synthetic no glasses: score %.2f\n", without.glasses_score);
  CHECK(!without.glasses);
  const FaceParse q = parse_face(without, &synthetic_model().topology(), synthetic_face({}).input);
  CHECK(cv::countNonZero(q.labels == static_cast<int>(FacePart::Glasses)) == 0);
}

TEST_CASE("synthetic: vertex labels are the majority of their patch") {
  SyntheticOptions o;
  o.fringe = true;
  const SyntheticFace f = synthetic_face(o);
  const FaceParse p = parse_face(model_of(o), &synthetic_model().topology(), f.input);
  REQUIRE(p.vertex_labels.size() == static_cast<size_t>(f.input.xy.cols()));
  int in_fringe = 0, fringe_hair = 0, in_skin = 0, skin_skin = 0;
  for (Eigen::Index v = 0; v < f.input.xy.cols(); ++v) {
    const cv::Point q(cvRound(f.input.xy(0, v)), cvRound(f.input.xy(1, v)));
    // Deep inside a region: its whole patch is that region.
    cv::Mat fr, sk;
    cv::erode(f.fringe, fr, cv::Mat(), {-1, -1}, 4);
    cv::erode(f.clean_skin, sk, cv::Mat(), {-1, -1}, 4);
    if (fr.at<uint8_t>(q)) ++in_fringe, fringe_hair += p.vertex_labels[static_cast<size_t>(v)] == static_cast<uint8_t>(FacePart::Hair);
    if (sk.at<uint8_t>(q)) ++in_skin, skin_skin += p.vertex_labels[static_cast<size_t>(v)] == static_cast<uint8_t>(FacePart::Skin);
  }
  std::printf("synthetic vertices: fringe %d/%d hair, clean %d/%d skin\n", fringe_hair, in_fringe, skin_skin, in_skin);
  REQUIRE(in_fringe >= 5);
  REQUIRE(in_skin >= 5);
  CHECK(fringe_hair == in_fringe);
  CHECK(skin_skin == in_skin);
}

TEST_CASE("synthetic: the labels move with the face (frame after frame, one parser)") {
  SyntheticOptions o;
  o.fringe = true;
  FaceParser parser(model_of(o), &synthetic_model().topology());
  FaceParse before = parser.parse(synthetic_face(o).input);
  o.shift = {3, 2};
  o.seed = 2;
  const SyntheticFace moved = synthetic_face(o);
  const FaceParse after = parser.parse(moved.input);
  // The first frame's labels shifted by the motion agree with the second's on the face's neighbourhood.
  cv::Mat shifted;
  cv::warpAffine(before.labels, shifted, cv::Matx23d(1, 0, 3, 0, 1, 2), before.labels.size(), cv::INTER_NEAREST);
  cv::Mat inside = (shifted != 0) | (after.labels != 0);
  const double same = static_cast<double>(cv::countNonZero((shifted == after.labels) & inside)) / cv::countNonZero(inside);
  std::printf("synthetic motion: %.4f of the labelled pixels agree\n", same);
  CHECK(same >= 0.97);
  CHECK(part_fraction(after, moved.fringe, {FacePart::Hair}) >= 0.9);
  const FaceParse none = parser.no_face({480, 480});
  CHECK(!none.valid);
  CHECK(cv::countNonZero(none.labels) == 0);
}

TEST_CASE("synthetic: the target's brows beside the new face are painted over, nothing else") {
  const SyntheticFace f = synthetic_face({});
  const FaceParse p = parse_face(model_of({}), &synthetic_model().topology(), f.input);
  // The new face covers the image's left half up to the right brow's inner
  // end: the right brow lies beside it, within 0.3 IOD for its inner part.
  const cv::Rect right = cv::boundingRect(f.brows & rect_of(f.image.size(), f.image.cols / 2, f.image.cols));
  REQUIRE(right.area() > 0);
  cv::Mat region = cv::Mat::zeros(f.image.size(), CV_8U);
  region(cv::Rect(0, 0, right.x - 2, f.image.rows)).setTo(255);
  cv::Mat out = f.image.clone();
  const int64_t found = erase_target_brows(out, region, p);
  const int reach = static_cast<int>(0.3 * f.iod);
  const cv::Mat near_brow = f.brows & rect_of(f.image.size(), right.x, right.x + reach - 4);
  const cv::Mat far = rect_of(f.image.size(), right.x + reach + 8, f.image.cols);
  cv::Mat grey;
  cv::cvtColor(out, grey, cv::COLOR_BGR2GRAY);
  cv::Mat skin_grey;
  cv::cvtColor(f.image, skin_grey, cv::COLOR_BGR2GRAY);
  const double brow_before = cv::mean(skin_grey, near_brow)[0], brow_after = cv::mean(grey, near_brow)[0];
  const double skin = cv::mean(skin_grey, f.clean_skin)[0];
  cv::Mat changed;
  cv::absdiff(out, f.image, changed);
  cv::cvtColor(changed, changed, cv::COLOR_BGR2GRAY);
  const int changed_in_region = cv::countNonZero(changed & region), changed_far = cv::countNonZero(changed & far);
  std::printf("synthetic brow erase: %lld px found; near brow grey %.1f -> %.1f (skin %.1f); changed in region %d, far %d\n",
              static_cast<long long>(found), brow_before, brow_after, skin, changed_in_region, changed_far);
  CHECK(found > 20);
  CHECK(std::abs(brow_after - skin) < 15);
  CHECK(skin - brow_before > 30);
  CHECK(changed_in_region == 0);
  CHECK(changed_far == 0);
}

TEST_CASE("synthetic: a target's brow under the blend's feather loses the target's share, the face inside it is kept") {
  // The new face (clean skin) reaches 12 px into the right brow; over its
  // outer 6 px the blend's ramp mixes in the target: α = distance / 7.
  const SyntheticFace f = synthetic_face({});
  const FaceParse p = parse_face(model_of({}), &synthetic_model().topology(), f.input);
  const cv::Rect right = cv::boundingRect(f.brows & rect_of(f.image.size(), f.image.cols / 2, f.image.cols));
  REQUIRE(right.area() > 0);
  const int edge = right.x + 12, feather = 6;
  cv::Mat region = cv::Mat::zeros(f.image.size(), CV_8U);
  region(cv::Rect(0, 0, edge, f.image.rows)).setTo(255);
  const cv::Vec3b new_skin(static_cast<uint8_t>(cv::mean(f.image, f.clean_skin)[0]), static_cast<uint8_t>(cv::mean(f.image, f.clean_skin)[1]),
                           static_cast<uint8_t>(cv::mean(f.image, f.clean_skin)[2]));
  cv::Mat blended = f.image.clone();
  for (int y = 0; y < blended.rows; ++y)
    for (int x = 0; x < edge; ++x) {
      const float alpha = std::min(1.0f, static_cast<float>(edge - x) / (feather + 1));
      cv::Vec3b& o = blended.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) o[c] = cv::saturate_cast<uint8_t>(alpha * new_skin[c] + (1 - alpha) * o[c]);
    }
  const cv::Mat under_ramp = f.brows & rect_of(f.image.size(), edge - feather, edge);
  const cv::Mat opaque = rect_of(f.image.size(), 0, edge - feather - 1);
  cv::Mat grey_before;
  cv::cvtColor(blended, grey_before, cv::COLOR_BGR2GRAY);
  const double skin = cv::mean(grey_before, f.clean_skin & opaque)[0];
  for (int px : {0, feather}) {
    cv::Mat out = blended.clone();
    erase_target_brows(out, region, p, nullptr, f.image, static_cast<float>(px));
    cv::Mat grey, changed;
    cv::cvtColor(out, grey, cv::COLOR_BGR2GRAY);
    cv::absdiff(grey, grey_before, changed);
    const double ramp_grey = cv::mean(grey, under_ramp)[0];
    const int changed_opaque = cv::countNonZero(changed & opaque);
    std::printf("synthetic brow under a %d px feather: grey %.1f -> %.1f (skin %.1f), changed where opaque %d\n", px,
                cv::mean(grey_before, under_ramp)[0], ramp_grey, skin, changed_opaque);
    CHECK(changed_opaque == 0);
    if (px == 0) CHECK(skin - ramp_grey > 30);  // without it the ramp keeps half the brow
    else CHECK(std::abs(ramp_grey - skin) < 15);
  }
}

TEST_CASE("a target's liner wing past the new eye is painted over, an eye the new face does not cover is left") {
  // A parse made by hand: on grey skin, an eye the region covers but for a
  // liner's wing past its corner, and a second eye wholly outside it.
  const cv::Size size(240, 160);
  cv::Mat target(size, CV_8UC3, cv::Scalar(150, 150, 150));
  FaceParse p;
  p.labels = cv::Mat(size, CV_8U, cv::Scalar(static_cast<int>(FacePart::Skin)));
  p.box = cv::Rect(0, 0, size.width, size.height);
  p.iod_px = 60;
  p.valid = true;
  cv::Mat covered_eye = cv::Mat::zeros(size, CV_8U), wing = cv::Mat::zeros(size, CV_8U), other_eye = cv::Mat::zeros(size, CV_8U);
  cv::ellipse(covered_eye, cv::Point(70, 80), cv::Size(24, 9), 0, 0, 360, 255, cv::FILLED);
  cv::line(wing, cv::Point(92, 78), cv::Point(118, 66), 255, 3);
  cv::ellipse(other_eye, cv::Point(190, 80), cv::Size(20, 8), 0, 0, 360, 255, cv::FILLED);
  for (const cv::Mat* m : {&covered_eye, &wing, &other_eye}) {
    target.setTo(cv::Scalar(40, 40, 40), *m);
    p.labels.setTo(static_cast<int>(FacePart::Eyes), *m);
  }
  cv::Mat region = cv::Mat::zeros(size, CV_8U);
  region(cv::Rect(0, 0, 100, size.height)).setTo(255);
  cv::Mat out = target.clone();  // the new face: clean skin of another grey over the region
  out.setTo(cv::Scalar(160, 160, 160), region);
  const cv::Mat wing_outside = wing & ~region;
  REQUIRE(cv::countNonZero(wing_outside) > 30);
  const int64_t found = erase_target_eye_fringes(out, region, p);
  cv::Mat grey, before;
  cv::cvtColor(out, grey, cv::COLOR_BGR2GRAY);
  cv::cvtColor(target, before, cv::COLOR_BGR2GRAY);
  cv::Mat changed;
  cv::absdiff(grey, before, changed);
  changed.setTo(0, region);
  const double wing_grey = cv::mean(grey, wing_outside)[0];
  const int other_changed = cv::countNonZero(changed & other_eye);
  std::printf("liner wing: %lld px found, wing grey 40 -> %.1f (skin 150/160), other eye's pixels changed %d\n",
              static_cast<long long>(found), wing_grey, other_changed);
  CHECK(found == cv::countNonZero(wing_outside));
  CHECK(wing_grey > 140);
  CHECK(other_changed == 0);
  CHECK(cv::countNonZero(changed & ~wing_outside & ~other_eye) <= 4 * cv::countNonZero(wing_outside));  // only around the wing
}

namespace {

// Per column of `mask`, the first row from the top that is 0 (its lower edge
// when filled from the top), and how far those rows stray from their
// straight-line fit.
double edge_straying(const cv::Mat& mask, int x0, int x1) {
  std::vector<double> xs, ys;
  for (int x = x0; x < x1; ++x) {
    int y = 0;
    while (y < mask.rows && mask.at<uint8_t>(y, x)) ++y;
    xs.push_back(x);
    ys.push_back(y);
  }
  const double n = static_cast<double>(xs.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t i = 0; i < xs.size(); ++i) sx += xs[i], sy += ys[i], sxx += xs[i] * xs[i], sxy += xs[i] * ys[i];
  const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx), icpt = (sy - slope * sx) / n;
  double worst = 0;
  for (size_t i = 0; i < xs.size(); ++i) worst = std::max(worst, std::abs(ys[i] - (icpt + slope * xs[i])));
  return worst;
}

cv::Mat staircase(cv::Size size, int step) {  // filled from the top down to a diagonal in steps of `step` px
  cv::Mat m = cv::Mat::zeros(size, CV_8U);
  for (int x = 0; x < size.width; ++x) m(cv::Rect(x, 0, 1, 30 + step * (x / step))).setTo(255);
  return m;
}

}  // namespace

TEST_CASE("a label's staircase outline comes out straight, a strand wider than sigma and the area are kept") {
  const cv::Mat stairs = staircase({160, 200}, 8);
  const cv::Mat smooth = smooth_outline(stairs, 4, 0.5);
  const double before = edge_straying(stairs, 20, 140), after = edge_straying(smooth, 20, 140);
  const double area_change = static_cast<double>(cv::countNonZero(smooth)) / cv::countNonZero(stairs) - 1;
  // A bar 6 px wide (1.5 σ) down the middle of an empty image, at level 0.35.
  cv::Mat strand = cv::Mat::zeros(120, 60, CV_8U);
  strand(cv::Rect(27, 10, 6, 100)).setTo(255);
  const cv::Mat kept = smooth_outline(strand, 4, 0.35);
  const int centre_kept = cv::countNonZero(kept(cv::Rect(30, 10, 1, 100)));
  // A straight edge at level 1/4 moves out by 0.67 sigma (2.7 px at 4).
  cv::Mat half = cv::Mat::zeros(80, 40, CV_8U);
  half(cv::Rect(0, 0, 40, 40)).setTo(255);
  const int grown_rows = cv::countNonZero(smooth_outline(half, 4, 0.25)(cv::Rect(20, 0, 1, 80))) - 40;
  std::printf("staircase of 8 px: edge strays %.1f px -> %.1f px, area %+.2f %%; a 6 px strand keeps %d/100 of its centre; "
              "an edge grows %d rows at level 1/4\n", before, after, 100 * area_change, centre_kept, grown_rows);
  CHECK(before > 3.5);
  CHECK(after < 1.6);
  CHECK(std::abs(area_change) < 0.02);
  CHECK(centre_kept >= 90);
  CHECK(grown_rows >= 2);
  CHECK(grown_rows <= 3);
  CHECK(cv::countNonZero(smooth_outline(cv::Mat::zeros(10, 10, CV_8U), 4, 0.5)) == 0);
  // A 1080p face's σ (8 px) over steps of 16: blurred on a shrunk mask.
  const cv::Mat big_stairs = staircase({320, 400}, 16);
  const cv::Mat big_smooth = smooth_outline(big_stairs, 8, 0.5);
  const double big_before = edge_straying(big_stairs, 40, 280), big_after = edge_straying(big_smooth, 40, 280);
  const double big_change = static_cast<double>(cv::countNonZero(big_smooth)) / cv::countNonZero(big_stairs) - 1;
  std::printf("staircase of 16 px, sigma 8: edge strays %.1f px -> %.1f px, area %+.2f %%\n", big_before, big_after,
              100 * big_change);
  CHECK(big_before > 7);
  CHECK(big_after < 2.5);
  CHECK(std::abs(big_change) < 0.02);
}

TEST_CASE("a target's hair down the new face's side comes back with a straight edge, not the parse's steps") {
  // The target's hair (dark) over the top right of the frame down to a
  // straight diagonal, and a parse made by hand that labels it in the
  // canvas' steps (8 px) about that line; a region of the whole frame, the
  // new face a flat grey beside the target's skin. Where the label passes
  // the hair the target's skin comes back: the edge between what came back
  // and the new face is the label's outline.
  const cv::Size size(160, 200);
  const cv::Mat labelled = staircase(size, 8);
  cv::Mat hair = cv::Mat::zeros(size, CV_8U);
  for (int x = 0; x < size.width; ++x) hair(cv::Rect(x, 0, 1, 26 + x)).setTo(255);
  cv::Mat target(size, CV_8UC3, cv::Scalar(140, 140, 140));
  target.setTo(cv::Scalar(30, 30, 30), hair);
  FaceParse p;
  p.labels = cv::Mat(size, CV_8U, cv::Scalar(static_cast<int>(FacePart::Skin)));
  p.labels.setTo(static_cast<int>(FacePart::Hair), labelled);
  p.box = cv::Rect(8, 8, size.width - 16, size.height - 16);
  p.iod_px = 130;  // σ 0.03 IOD = 3.9 px
  p.valid = true;
  cv::Mat region = cv::Mat::zeros(size, CV_8U);
  region(cv::Rect(10, 10, size.width - 20, size.height - 20)).setTo(255);  // the hair reaches in past its edge
  cv::Mat out = target.clone();
  out.setTo(cv::Scalar(170, 170, 170), region);
  REQUIRE(overlay_target_front(out, target, region, p) > 0);
  cv::Mat grey, back;
  cv::cvtColor(out, grey, cv::COLOR_BGR2GRAY);
  cv::threshold(grey, back, 165, 255, cv::THRESH_BINARY_INV);  // the target's, or mostly
  const double straying = edge_straying(back, 30, 130), label = edge_straying(labelled, 30, 130);
  cv::Mat deep_hair;  // the hair 3 px or more from its edge, inside the region
  cv::erode(hair, deep_hair, cv::Mat(), cv::Point(-1, -1), 3);
  deep_hair &= region;
  const double kept = cv::mean(grey, deep_hair)[0];
  std::printf("hair over the new face: the edge of what came back strays %.1f px (the labels' %.1f); the hair's grey %.1f (30)\n",
              straying, label, kept);
  CHECK(label > 3.5);
  CHECK(straying < 1.6);
  CHECK(kept < 34);
}

TEST_CASE("a source's hair hanging from above the eyes down a cheek stays out, a thin dark rim and a lone shadow do not") {
  // A 400 px frame, eyes on the line y = 200 (up is −y), an eye distance of
  // 100 px; and the same twice the size (the work is done on a coarser grid).
  for (int s : {1, 2}) {
    FaceParse p;
    p.labels = cv::Mat(400 * s, 400 * s, CV_8U, cv::Scalar(static_cast<int>(FacePart::Skin)));
    p.box = cv::Rect(0, 0, 400 * s, 400 * s);
    p.iod_px = 100 * s;
    p.valid = true;
    auto R = [s](int x, int y, int w, int h) { return cv::Rect(x * s, y * s, w * s, h * s); };
    const auto hair = static_cast<int>(FacePart::Hair);
    cv::rectangle(p.labels, R(0, 0, 400, 120), cv::Scalar(hair), cv::FILLED);    // the head's hair
    cv::rectangle(p.labels, R(60, 120, 20, 200), cv::Scalar(hair), cv::FILLED);  // a strand, 0.2 wide, down to y 320
    cv::rectangle(p.labels, R(340, 120, 4, 200), cv::Scalar(hair), cv::FILLED);  // a rim, 0.04 wide, joined at the top
    cv::rectangle(p.labels, R(68, 320, 4, 12), cv::Scalar(hair), cv::FILLED);    // the strand's tip, thinner than the opening
    cv::rectangle(p.labels, R(180, 300, 40, 30), cv::Scalar(hair), cv::FILLED);  // a shadow under the mouth, alone
    EyeLine eyes;
    eyes.point = cv::Point2f(200.0f * s, 200.0f * s);
    eyes.up = cv::Point2f(0, -1);
    const cv::Mat out = foreign_mask(p, eyes);
    auto share = [&](cv::Rect r) { return cv::countNonZero(out(r)) / static_cast<double>(r.area()); };
    const double strand = share(R(60, 201, 20, 119)), rim = share(R(340, 201, 4, 119)), shadow = share(R(180, 300, 40, 30)),
                 head = share(R(0, 0, 400, 120)), skin = share(R(100, 150, 200, 140));
    std::printf("hanging hair (x%d): strand below the eyes %.3f, rim %.3f, lone shadow %.3f, head %.3f, skin %.3f\n", s,
                strand, rim, shadow, head, skin);
    CHECK(strand >= 0.98);  // all of it, or all but its end's corners
    CHECK(rim == 0.0);
    CHECK(shadow == 0.0);
    CHECK(head == 1.0);
    CHECK(skin == 0.0);
    CHECK(share(R(340, 121, 4, 78)) == 1.0);  // above the line the thin rim is hair over a temple, as before
    CHECK(share(R(68, 320, 4, 12)) == 1.0);   // the tip goes with its strand
    const cv::Mat strands = hanging_strands(p, eyes);
    CHECK(cv::countNonZero(strands(R(0, 0, 400, 200))) == 0);  // nothing above the line
    CHECK(cv::countNonZero(strands(R(60, 201, 20, 119))) == cv::countNonZero(out(R(60, 201, 20, 119))));
  }
}

TEST_CASE("a strand down a cheek is painted over from the skin around it, its dark edge too, and nothing else") {
  // Skin with a left-to-right shading ramp; a dark strand 24 px wide from
  // above the eye line (y 200) down to y 330, whose outer 4 px each side are
  // half hair, half skin and read as skin; an eye beside it; an eye
  // distance of 100 px.
  const int n = 400;
  cv::Mat image(n, n, CV_8UC3);
  auto skin_at = [](int x) { return cv::Vec3b(150, static_cast<uint8_t>(150 + x / 10), static_cast<uint8_t>(200 + x / 10)); };
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) image.at<cv::Vec3b>(y, x) = skin_at(x);
  cv::rectangle(image, cv::Rect(58, 120, 24, 210), cv::Scalar(40, 30, 45), cv::FILLED);
  for (int side : {0, 1}) cv::rectangle(image, cv::Rect(side ? 82 : 54, 120, 4, 210), cv::Scalar(95, 90, 120), cv::FILLED);
  cv::rectangle(image, cv::Rect(120, 205, 40, 20), cv::Scalar(30, 30, 30), cv::FILLED);  // the eye
  FaceParse p;
  p.labels = cv::Mat(n, n, CV_8U, cv::Scalar(static_cast<int>(FacePart::Skin)));
  p.labels(cv::Rect(0, 0, n, 120)).setTo(static_cast<int>(FacePart::Hair));
  p.labels(cv::Rect(58, 120, 24, 210)).setTo(static_cast<int>(FacePart::Hair));
  p.labels(cv::Rect(120, 205, 40, 20)).setTo(static_cast<int>(FacePart::Eyes));
  p.box = cv::Rect(0, 0, n, n);
  p.iod_px = 100;
  p.valid = true;
  EyeLine eyes;
  eyes.point = cv::Point2f(200, 200);
  eyes.up = cv::Point2f(0, -1);
  const cv::Mat before = image.clone();
  const cv::Mat coverage(n, n, CV_8U, cv::Scalar(255));
  const cv::Mat hanging = hanging_strands(p, eyes);
  cv::Mat strands = hanging.clone();
  const int64_t painted = fill_strands(image, p, strands, coverage);
  // How far the strand's place (its edge included) is from the skin that
  // was there, below the eye line, and what changed elsewhere.
  double worst = 0, sum = 0;
  int count = 0;
  for (int y = 210; y < 325; ++y)
    for (int x = 54; x < 86; ++x) {
      const cv::Vec3b a = image.at<cv::Vec3b>(y, x), b = skin_at(x);
      double d = 0;
      for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(static_cast<double>(a[c]) - b[c]));
      worst = std::max(worst, d);
      sum += d;
      ++count;
    }
  cv::Mat diff;
  cv::absdiff(image, before, diff);
  cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
  const int eye_changed = cv::countNonZero(diff(cv::Rect(120, 205, 40, 20)));
  const int far_changed = cv::countNonZero(diff(cv::Rect(150, 240, 250, 160)));
  const int above_changed = cv::countNonZero(diff(cv::Rect(54, 120, 32, 55)));  // more than 0.25 IOD above the line
  std::printf("strand fill: %lld px painted; below the eyes off the skin by %.1f mean, %.1f worst; changed: eye %d, far skin %d, above the line %d\n",
              static_cast<long long>(painted), sum / count, worst, eye_changed, far_changed, above_changed);
  CHECK(painted > 24 * 110);
  CHECK(sum / count < 4);  // the strand and its edge are skin again
  CHECK(worst < 20);
  CHECK(eye_changed == 0);
  CHECK(far_changed == 0);
  CHECK(above_changed == 0);  // above the line it is foreign hair, kept out, not painted (its edge fades in)
  CHECK(cv::countNonZero(hanging) > 24 * 110);
  CHECK(cv::countNonZero(strands) == 0);  // all of it painted: nothing of it is left foreign
  // With no skin to paint from, nothing is painted.
  cv::Mat all_hair = before.clone();
  FaceParse q = p;
  q.labels.setTo(static_cast<int>(FacePart::Hair));
  cv::Mat left = hanging.clone();
  CHECK(fill_strands(all_hair, q, left, coverage) == 0);
  CHECK(cv::norm(all_hair, before, cv::NORM_INF) == 0);
  CHECK(cv::countNonZero(left) == cv::countNonZero(hanging));  // all of it still foreign
  // Along the edge of what is drawn a strand is the face's edge: left as it is, and foreign.
  cv::Mat edge_image = before.clone(), edge_strands = hanging.clone();
  cv::Mat drawn = coverage.clone();
  drawn(cv::Rect(0, 0, 70, n)).setTo(0);  // the face ends in the middle of the strand
  fill_strands(edge_image, p, edge_strands, drawn);
  cv::Mat edge_diff;
  cv::absdiff(edge_image, before, edge_diff);
  cv::cvtColor(edge_diff, edge_diff, cv::COLOR_BGR2GRAY);
  const int edge_changed = cv::countNonZero(edge_diff(cv::Rect(70, 210, 6, 110)));
  std::printf("strand at the face's edge: %d px of its drawn part within 0.06 IOD of the edge painted\n", edge_changed);
  CHECK(edge_changed == 0);
  CHECK(cv::countNonZero(edge_strands(cv::Rect(70, 210, 6, 110))) == cv::countNonZero(hanging(cv::Rect(70, 210, 6, 110))));
}

TEST_CASE("synthetic: a target's beard comes back over the new skin, never over the new lips") {
  const SyntheticFace f = synthetic_face({});
  const Topology& topo = synthetic_model().topology();
  const cv::Size size = f.image.size();
  // The target's beard: a band from under the nose to the chin, around the mouth.
  cv::Rect lips_box;
  {
    std::vector<cv::Point> lips;
    for (int l = 48; l < 60; ++l) {
      const auto v = static_cast<Eigen::Index>(topo.landmarks[static_cast<size_t>(l)]);
      lips.emplace_back(cvRound(f.input.xy(0, v)), cvRound(f.input.xy(1, v)));
    }
    lips_box = cv::boundingRect(lips);
  }
  const int pad = static_cast<int>(0.25 * f.iod);
  const cv::Rect beard_box(lips_box.x - pad, lips_box.y - pad, lips_box.width + 2 * pad, lips_box.height + 2 * pad);
  FaceParse parse;
  parse.valid = true;
  parse.iod_px = f.iod;
  parse.box = cv::Rect(0, 0, size.width, size.height);
  parse.labels = cv::Mat::zeros(size, CV_8U);
  parse.labels(beard_box).setTo(static_cast<uint8_t>(FacePart::FacialHair));
  const cv::Mat target(size, CV_8UC3, cv::Scalar(40, 40, 40));
  cv::Mat out(size, CV_8UC3, cv::Scalar(200, 200, 200));
  cv::Mat region = cv::Mat::zeros(size, CV_8U);
  region(cv::Rect(0, 0, size.width, beard_box.y + beard_box.height - pad / 2)).setTo(255);  // the chin's bottom outside
  const int64_t n = overlay_target_beard(out, target, region, parse, topo, f.input.xy);
  cv::Mat grey;
  cv::cvtColor(out, grey, cv::COLOR_BGR2GRAY);
  // Beside the mouth, well inside the beard: the target's beard.
  const cv::Rect cheek_side(beard_box.x + 2, lips_box.y, pad / 2, lips_box.height);
  const double beard = cv::mean(grey(cheek_side))[0];
  // The new lips' centre: the new face.
  const cv::Rect lips_core(lips_box.x + lips_box.width / 3, lips_box.y + lips_box.height / 3, lips_box.width / 3,
                           std::max(1, lips_box.height / 3));
  const double lips = cv::mean(grey(lips_core))[0];
  // Outside the region (the chin's bottom): untouched.
  const cv::Rect below(beard_box.x, beard_box.y + beard_box.height - pad / 2 + 1, beard_box.width, pad / 2 - 1);
  const double outside = cv::mean(grey(below))[0];
  std::printf("synthetic beard: %lld px put back; beside the mouth %.1f, new lips %.1f, outside the region %.1f\n",
              static_cast<long long>(n), beard, lips, outside);
  CHECK(n > 100);
  CHECK(beard < 60);
  CHECK(lips == 200);
  CHECK(outside == 200);
}

TEST_CASE("parse: errors name the problem") {
  const SyntheticFace f = synthetic_face({});
  const ParseModel m = model_of({});
  FaceInput bad = f.input;
  bad.image = cv::Mat(10, 10, CV_8U);
  CHECK_THROWS_WITH(parse_face(m, &synthetic_model().topology(), bad), Catch::Contains("not 8-bit BGR"));
  FaceInput none = f.input;
  none.landmarks.reset();
  none.xy.resize(2, 0);
  CHECK_THROWS_WITH(parse_face(m, nullptr, none), Catch::Contains("neither landmarks nor a mesh"));
  CHECK_THROWS_WITH(parse_face(m, nullptr, f.input), Catch::Contains("without its topology"));
  ParseOptions other;
  other.pixels_per_iod = 32;
  CHECK_THROWS_WITH(FaceParser(m, &synthetic_model().topology(), other), Catch::Contains("another pixels_per_iod"));
  CHECK_THROWS_WITH(build_parse_model({}, nullptr), Catch::Contains("at least one face"));
}
