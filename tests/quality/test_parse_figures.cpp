// The figures that read the face parse (quality.h) on drawn faces whose
// faults are known: a fringe pasted onto clean skin, rims erased on one side,
// brows removed or doubled, specks.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/quality/quality.h"
#include "../parse/synthetic_face.h"

using namespace facebooth;
using namespace facebooth::test;

namespace {

ParseModel model_of(const SyntheticOptions& o) {
  std::vector<FaceInput> faces;
  for (uint64_t seed : {21u, 22u}) {
    SyntheticOptions s = o;
    s.seed = seed;
    faces.push_back(synthetic_face(s).input);
  }
  return build_parse_model(faces, &synthetic_model().topology());
}

cv::Mat face_region(const FaceParse& p) { return p.labels != static_cast<int>(FacePart::Background); }

}  // namespace

// A composite's new skin: the target's skin moved by a few levels (another
// person's, colour-matched), inside the face region.
cv::Mat new_skin(const cv::Mat& target, const cv::Mat& region) {
  cv::Mat out = target.clone();
  cv::Mat shifted;
  cv::add(target, cv::Scalar(14, 10, -16), shifted);
  shifted.copyTo(out, region);
  return out;
}

TEST_CASE("source hair in skin: a fringe pasted onto a new face is counted, a new face without it is not") {
  SyntheticOptions src_o;
  src_o.fringe = true;
  const SyntheticFace src = synthetic_face(src_o), tgt = synthetic_face({});
  const ParseModel source = model_of(src_o), target = model_of({});
  HairMap hair;
  const FaceParse sp = parse_face(source, &synthetic_model().topology(), src.input);
  hair.add(sp.labels, sp.box, *src.input.landmarks);
  REQUIRE_FALSE(hair.empty());
  const FaceParse tp = parse_face(target, &synthetic_model().topology(), tgt.input);
  const cv::Mat region = face_region(tp);
  const auto& lm = *tgt.input.landmarks;
  const cv::Mat clean = new_skin(tgt.image, region);
  cv::Mat pasted = clean.clone();
  src.image.copyTo(pasted, src.fringe);
  cv::Mat marks;
  const PartCount none = source_hair_in_skin(tgt.image, tgt.image, tp.labels, region, lm, hair);
  const PartCount skin = source_hair_in_skin(clean, tgt.image, tp.labels, region, lm, hair);
  const PartCount bad = source_hair_in_skin(pasted, tgt.image, tp.labels, region, lm, hair, &marks);
  const int fringe_on_skin = cv::countNonZero(src.fringe & (tp.labels == static_cast<int>(FacePart::Skin)));
  std::printf("source hair in skin: unchanged %lld px, new skin %lld px (%.4f), pasted fringe %lld px of %d (%.4f)\n",
              static_cast<long long>(none.pixels), static_cast<long long>(skin.pixels), skin.fraction,
              static_cast<long long>(bad.pixels), fringe_on_skin, bad.fraction);
  CHECK(none.pixels == 0);
  CHECK(skin.pixels == 0);
  CHECK(static_cast<double>(bad.pixels) >= 0.8 * fringe_on_skin);
  CHECK(bad.pixels <= fringe_on_skin + 20);
  CHECK(cv::countNonZero(marks) == bad.pixels);
  CHECK(cv::countNonZero(marks & ~src.fringe) <= 20);  // the marks lie on the fringe
}

TEST_CASE("occluder kept: whole rims are kept, rims erased on one side are half there") {
  SyntheticOptions o;
  o.glasses = true;
  const SyntheticFace t = synthetic_face(o);
  const FaceParse tp = parse_face(model_of(o), &synthetic_model().topology(), t.input);
  const cv::Mat region = face_region(tp);
  const OccluderKept whole = occluder_kept(t.image, t.image, tp.labels, region);
  cv::Mat half = t.image.clone();
  cv::Mat right_rims = t.rims.clone();
  right_rims(cv::Rect(0, 0, 240, 480)).setTo(0);
  cv::Mat dil;
  cv::dilate(right_rims, dil, cv::Mat(), {-1, -1}, 2);
  half.setTo(cv::Scalar(125, 150, 205), dil);  // the new face's skin where the right lens' rims were
  const OccluderKept cut = occluder_kept(half, t.image, tp.labels, region);
  std::printf("occluder kept: whole %.3f (worst side %.3f), right erased %.3f (worst side %.3f), %lld px\n", whole.kept,
              whole.worst_side, cut.kept, cut.worst_side, static_cast<long long>(cut.pixels));
  CHECK(whole.kept == 1.0);
  CHECK(whole.worst_side == 1.0);
  CHECK(cut.kept == Approx(0.5).margin(0.12));
  CHECK(cut.worst_side <= 0.1);
  const OccluderKept none = occluder_kept(t.image, t.image, tp.labels, region, {FacePart::Mouth, FacePart::Occluder});
  CHECK(none.pixels > 0);  // the mouth is there; with no such part kept is NaN
  const OccluderKept nothing = occluder_kept(t.image, t.image, cv::Mat::zeros(t.image.size(), CV_8U), region);
  CHECK(std::isnan(nothing.kept));
}

TEST_CASE("brow presence and contrast: drawn brows show, removed brows or one of them do not, a second pair above is seen") {
  const SyntheticFace f = synthetic_face({});
  const FaceParse p = parse_face(model_of({}), &synthetic_model().topology(), f.input);
  const auto& lm = *f.input.landmarks;
  const BrowPresence with = brow_presence(f.image, lm, p.labels);
  cv::Mat bare = f.image.clone();
  cv::Mat grown;
  cv::dilate(f.brows, grown, cv::Mat(), {-1, -1}, 2);
  bare.setTo(cv::Scalar(125, 150, 205), grown);
  const BrowPresence without = brow_presence(bare, lm, p.labels);
  cv::Mat doubled = f.image.clone();
  cv::Mat above;
  cv::warpAffine(f.brows, above, cv::Matx23d(1, 0, 0, 0, 1, -30), f.brows.size());
  doubled.setTo(cv::Scalar(50, 60, 80), above);
  const BrowPresence two = brow_presence(doubled, lm, p.labels);
  std::printf("brow presence (L levels): drawn %.1f / above %.1f, removed %.1f, doubled above %.1f\n", with.brows,
              with.above, without.brows, two.above);
  CHECK(with.brows >= 50);
  CHECK(std::abs(with.above) <= 8);
  CHECK(without.brows <= 10);
  CHECK(two.above >= 50);
  // The contrast the meter compares with the source's: the weaker side, by strips.
  const double c_with = brow_contrast(f.image, lm, p.labels), c_without = brow_contrast(bare, lm, p.labels);
  cv::Mat one = f.image.clone();
  cv::Mat right = cv::Mat::zeros(grown.size(), CV_8U);
  const int cut = cvRound((lm[21].x + lm[22].x) / 2);
  grown(cv::Rect(cut, 0, grown.cols - cut, grown.rows)).copyTo(right(cv::Rect(cut, 0, grown.cols - cut, grown.rows)));
  one.setTo(cv::Scalar(125, 150, 205), right);
  const double c_one = brow_contrast(one, lm, p.labels);
  std::printf("brow contrast: drawn %.3f, removed %.3f, one brow gone %.3f\n", c_with, c_without, c_one);
  CHECK(c_with >= 0.3);
  CHECK(c_without <= 0.05);
  CHECK(c_one <= 0.1 * c_with);
}

TEST_CASE("target brows showing: the target's brows kept over a new face are seen, new brows and the same face are not") {
  const SyntheticFace f = synthetic_face({});
  const FaceParse p = parse_face(model_of({}), &synthetic_model().topology(), f.input);
  const auto& lm = *f.input.landmarks;
  const cv::Mat region = face_region(p);
  // A new face with the target's brows left as they were.
  cv::Mat kept = new_skin(f.image, region);
  f.image.copyTo(kept, f.brows);
  // A new face with its own brows: the new skin, the brows a little darker and 4 px higher.
  cv::Mat own = new_skin(f.image, region);
  cv::Mat grown, higher;
  cv::dilate(f.brows, grown, cv::Mat(), {-1, -1}, 2);
  own.setTo(cv::Scalar(139, 160, 189), grown);
  cv::warpAffine(f.brows, higher, cv::Matx23d(1, 0, 0, 0, 1, -4), f.brows.size());
  own.setTo(cv::Scalar(40, 48, 66), higher);
  cv::Mat marks;
  const double same = target_brows_showing(f.image, f.image, lm, p.labels);
  const double showing = target_brows_showing(kept, f.image, lm, p.labels, &marks);
  const double fresh = target_brows_showing(own, f.image, lm, p.labels);
  std::printf("target brows showing: same face %.3f, kept over a new face %.3f, new brows %.3f\n", same, showing, fresh);
  CHECK(std::abs(same) <= 0.05);
  CHECK(showing >= 0.8);
  CHECK(fresh <= 0.1);
  CHECK(cv::countNonZero(marks & f.brows) >= 0.8 * cv::countNonZero(marks));
}

TEST_CASE("specks: isolated off-colour pixels on the skin are counted one by one, a clean face has none") {
  const SyntheticFace f = synthetic_face({});
  const ParseModel m = model_of({});
  const FaceParse p = parse_face(m, &synthetic_model().topology(), f.input);
  const cv::Mat skin = speck_zone(p.labels, face_region(p), *f.input.landmarks);
  REQUIRE(cv::countNonZero(skin) > 10000);
  const Specks clean = count_specks(f.image, f.image, skin, m, m);
  cv::Mat specked = f.image.clone();
  int placed = 0;
  for (int y = 0; y < 480 && placed < 20; y += 9)
    for (int x = 0; x < 480 && placed < 20; x += 9) {
      if (x + 6 < 480 && y + 6 < 480 && cv::countNonZero(skin(cv::Rect(x, y, 6, 6))) == 36 && (x / 9 + y / 9) % 3 == 0) {
        specked(cv::Rect(x + 2, y + 2, 2, 2)).setTo(placed % 2 ? cv::Scalar(0, 255, 0) : cv::Scalar(255, 255, 255));
        ++placed;
      }
    }
  REQUIRE(placed == 20);
  cv::Mat marks;
  const Specks bad = count_specks(specked, f.image, skin, m, m, 24, 16, &marks);
  // A speck the target has at the same place is its own (a mole): not counted.
  const Specks own = count_specks(specked, specked, skin, m, m);
  std::printf("specks: clean %lld, with 20 placed %lld (%lld px)\n", static_cast<long long>(clean.specks),
              static_cast<long long>(bad.specks), static_cast<long long>(bad.pixels));
  CHECK(clean.specks == 0);
  CHECK(bad.specks == 20);
  CHECK(bad.pixels == 80);
  CHECK(cv::countNonZero(marks) == 80);
  CHECK(own.specks == 0);
}

TEST_CASE("specks: a thin line across the skin whose colour the models explain in parts is not specks, a speck beside it is") {
  const SyntheticFace f = synthetic_face({});
  const ParseModel m = model_of({});
  const FaceParse p = parse_face(m, &synthetic_model().topology(), f.input);
  const cv::Mat skin = speck_zone(p.labels, face_region(p), *f.input.landmarks);
  // A row with 84 zone pixels in a run: a rim's line of 76 px across it,
  // white (no class explains it) and the hair's grey (the hair explains it)
  // by turns of 3 px, as a rim of the source's glasses comes out.
  int row = -1, x0 = -1;
  for (int y = 0; y < 480 && row < 0; y += 4) {
    int run = 0;
    for (int x = 0; x < 480; ++x) {
      run = skin.at<uint8_t>(y, x) ? run + 1 : 0;
      if (run == 84 && cv::countNonZero(skin(cv::Rect(x - 83, std::max(0, y - 8), 84, 17))) == 84 * 17) {
        row = y, x0 = x - 79;
        break;
      }
    }
  }
  REQUIRE(row >= 0);
  cv::Mat lined = f.image.clone();
  for (int x = 0; x < 76; ++x)
    lined.at<cv::Vec3b>(row, x0 + x) = (x / 3) % 2 ? cv::Vec3b(150, 150, 150) : cv::Vec3b(255, 255, 255);
  const Specks line = count_specks(lined, f.image, skin, m, m);
  // The same white pieces on their own, 6 px apart: each is a speck.
  cv::Mat dotted = f.image.clone();
  int dots = 0;
  for (int x = 0; x < 76; x += 6, ++dots) dotted.at<cv::Vec3b>(row, x0 + x) = cv::Vec3b(255, 255, 255);
  const Specks apart = count_specks(dotted, f.image, skin, m, m);
  // And one speck 6 px below the line: still counted.
  cv::Mat both = lined.clone();
  both(cv::Rect(x0 + 30, row + 6, 2, 2)).setTo(cv::Scalar(255, 255, 255));
  const Specks beside = count_specks(both, f.image, skin, m, m);
  std::printf("specks: a 76 px line in pieces %lld, %d dots %lld, the line and a speck %lld\n",
              static_cast<long long>(line.specks), dots, static_cast<long long>(apart.specks),
              static_cast<long long>(beside.specks));
  CHECK(line.specks == 0);
  CHECK(apart.specks == dots);
  CHECK(beside.specks == 1);

  // A bright nose pad beside the nose, 0.25 IOD below the eyes: a speck,
  // unless the source wears glasses (its bridge and pads come with them).
  const auto& lm = *f.input.landmarks;
  cv::Point2f mid(0, 0);
  for (int i = 36; i < 48; ++i) mid += lm[static_cast<size_t>(i)] * (1.0f / 12.0f);
  const cv::Point pad(cvRound(mid.x + 0.12 * f.iod), cvRound(mid.y + 0.25 * f.iod));
  const cv::Mat plain = speck_zone(p.labels, face_region(p), lm), spectacled = speck_zone(p.labels, face_region(p), lm, true);
  REQUIRE(cv::countNonZero(plain(cv::Rect(pad.x - 2, pad.y - 2, 6, 6))) == 36);
  cv::Mat padded = f.image.clone();
  padded(cv::Rect(pad.x, pad.y, 2, 2)).setTo(cv::Scalar(255, 255, 255));
  CHECK(count_specks(padded, f.image, plain, m, m).specks == 1);
  CHECK(count_specks(padded, f.image, spectacled, m, m).specks == 0);
  CHECK(cv::countNonZero(plain) - cv::countNonZero(spectacled) < 0.6 * f.iod * 0.65 * f.iod + 1);
}

TEST_CASE("target face inside: a notch where the target's own cheek shows through is counted, a colour-matched new skin is not") {
  const SyntheticFace f = synthetic_face({});
  const ParseModel m = model_of({});
  const FaceParse p = parse_face(m, &synthetic_model().topology(), f.input);
  const cv::Mat region = face_region(p);
  const cv::Mat zone = speck_zone(p.labels, region, *f.input.landmarks);
  const auto& lm = *f.input.landmarks;
  // Skin with a texture of its own (pores, stubble): the target's, and
  // another person's, colour-matched, with another.
  auto textured = [&](const cv::Mat& image, uint64_t seed) {
    cv::Mat noise(image.size(), CV_16SC3), out;
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, 0, 5);
    cv::Mat wide;
    image.convertTo(wide, CV_16SC3);
    cv::Mat sum = wide + noise;
    sum.convertTo(out, CV_8UC3);
    return out;
  };
  const cv::Mat target = textured(f.image, 1);
  cv::Mat result = target.clone();
  textured(f.image, 2).copyTo(result, region);
  const double iod = cv::norm((lm[36] + lm[39]) * 0.5f - (lm[42] + lm[45]) * 0.5f);
  const PartCount clean = target_face_inside(result, target, zone, region, lm);
  // A notch 0.3 IOD across (as the seam cut beside a mouth) where the skin
  // below the eyes is widest (a cheek).
  cv::Mat depth;
  cv::distanceTransform(zone, depth, cv::DIST_L2, 3);
  const int eyes_y = cvRound(std::max(lm[41].y, lm[46].y) + 0.3 * iod);
  depth(cv::Rect(0, 0, depth.cols, eyes_y)).setTo(0);
  double deepest = 0;
  cv::Point at;
  cv::minMaxLoc(depth, nullptr, &deepest, nullptr, &at);
  REQUIRE(deepest >= 0.15 * iod);
  cv::Mat notch = cv::Mat::zeros(result.size(), CV_8U);
  cv::circle(notch, at, cvRound(0.15 * iod), 255, cv::FILLED);
  REQUIRE(cv::countNonZero(notch & zone) == cv::countNonZero(notch));
  cv::Mat holed = result.clone();
  target.copyTo(holed, notch);
  cv::Mat marks;
  const PartCount hole = target_face_inside(holed, target, zone, region, lm, &marks);
  const PartCount same = target_face_inside(target, target, zone, region, lm);
  std::printf("target face inside: clean %.4f (%lld px), notch %.4f (%lld px of %d), unchanged %.4f\n", clean.fraction,
              static_cast<long long>(clean.pixels), hole.fraction, static_cast<long long>(hole.pixels), cv::countNonZero(notch),
              same.fraction);
  CHECK(clean.fraction < 0.002);
  CHECK(hole.pixels >= 0.4 * cv::countNonZero(notch));  // less a rim of the texture window (σ 0.06 IOD) wide
  CHECK(cv::countNonZero(marks & ~notch) <= 0.1 * cv::countNonZero(notch));
  CHECK(hole.fraction > ParseFigures::kInsideFault / 2);
  CHECK(same.fraction > 0.9);  // the target unchanged: all of it (one person: evaluate_result does not judge it)
}

TEST_CASE("skin cast: a new skin of either face's tone or between them has none, a grey-green one is off both") {
  SyntheticOptions dark;
  dark.skin = cv::Scalar(70, 100, 150);  // a darker, browner source
  SyntheticOptions grey;
  grey.skin = cv::Scalar(135, 150, 140);  // the target's lightness, its red gone: grey-green
  const ParseModel source = model_of(dark), target = model_of({});
  const SyntheticFace t = synthetic_face({}), s = synthetic_face(dark), g = synthetic_face(grey);
  const FaceParse p = parse_face(target, &synthetic_model().topology(), t.input);
  const cv::Mat zone = speck_zone(p.labels, face_region(p), *t.input.landmarks);
  REQUIRE(cv::countNonZero(zone) > 10000);
  cv::Mat between;
  cv::addWeighted(t.image, 0.5, s.image, 0.5, 0, between);
  const double own = skin_cast(t.image, t.image, zone, source, target), theirs = skin_cast(s.image, t.image, zone, source, target);
  const double mid = skin_cast(between, t.image, zone, source, target), cast = skin_cast(g.image, t.image, zone, source, target);
  std::printf("skin cast: target's tone %.2f, source's %.2f, between %.2f, grey-green %.2f\n", own, theirs, mid, cast);
  CHECK(own < 1.5);
  CHECK(theirs < 1.5);
  CHECK(mid < 2.0);
  CHECK(cast > ParseFigures::kCastFault);
  // Too little skin to judge, or no skin model: not judged.
  cv::Mat few = cv::Mat::zeros(zone.size(), CV_8U);
  few(cv::Rect(200, 300, 10, 10)) = 255;
  few &= zone;
  CHECK(std::isnan(skin_cast(g.image, t.image, few, source, target)));
  CHECK(std::isnan(skin_cast(g.image, t.image, zone, ParseModel{}, target)));
  CHECK_THROWS_AS(skin_cast(g.image, t.image, cv::Mat(10, 10, CV_8U), source, target), Error);
}
