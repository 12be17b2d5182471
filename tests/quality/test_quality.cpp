// The quality evaluator on synthetic frames whose answers are known: seam
// visibility of a hard paste vs a Poisson blend, exact hole and artefact
// counts, background PSNR.
#include <catch2/catch.hpp>

#include <cmath>

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "pipeline/quality/quality.h"

using namespace facebooth;

namespace {

const cv::Size kSize(320, 240);
const cv::Point kCentre(160, 120);

// A smooth "skin" image: base colour, a gentle gradient, blurred noise of ±~6 levels.
cv::Mat skin(cv::Vec3f base, uint64_t seed) {
  cv::Mat noise(kSize, CV_32FC3);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, 12);
  cv::GaussianBlur(noise, noise, {0, 0}, 2);
  cv::Mat img(kSize, CV_32FC3);
  for (int y = 0; y < kSize.height; ++y)
    for (int x = 0; x < kSize.width; ++x)
      img.at<cv::Vec3f>(y, x) = base + cv::Vec3f(1, 1, 1) * (0.08f * static_cast<float>(x - 160)) + noise.at<cv::Vec3f>(y, x);
  cv::Mat out;
  img.convertTo(out, CV_8UC3);
  return out;
}

cv::Mat ellipse_mask(cv::Size axes) {
  cv::Mat m = cv::Mat::zeros(kSize, CV_8U);
  cv::ellipse(m, kCentre, axes, 0, 0, 360, 255, cv::FILLED);
  return m;
}

FaceFrame face(const cv::Mat& image, const cv::Mat& mask) {
  FaceFrame f;
  f.image = image;
  f.mask = mask;
  return f;
}

// Hard paste and Poisson blend of a differently coloured, differently textured patch.
struct Composites {
  cv::Mat target, face_mask, patch_mask, hard, poisson;
};
Composites composites() {
  Composites c;
  c.target = skin({120, 150, 200}, 1);
  c.face_mask = ellipse_mask({70, 90});
  c.patch_mask = ellipse_mask({50, 65});
  const cv::Mat source = skin({80, 165, 225}, 2);  // shifted by (−40, +15, +25) levels, its own texture
  c.hard = c.target.clone();
  source.copyTo(c.hard, c.patch_mask);
  cv::seamlessClone(source, c.target, c.patch_mask, kCentre, c.poisson, cv::NORMAL_CLONE);
  return c;
}

}  // namespace

TEST_CASE("quality: seam visibility is high for a hard paste, low for a Poisson blend") {
  const Composites c = composites();
  QualityOptions o;
  o.flicker = false;
  const QualityMeter meter(o);
  const cv::Mat zone = QualityMeter::face_zone(c.face_mask, std::nullopt);
  const double hard = meter.seam_visibility(c.hard, c.target, zone);
  const double poisson = meter.seam_visibility(c.poisson, c.target, zone);
  const double none = meter.seam_visibility(c.target, c.target, zone);
  INFO("hard " << hard << ", poisson " << poisson << ", untouched " << none);
  // The shift is ‖(−40, 15, 25)‖ = 49 levels; measured: hard 50.2, Poisson 4.9.
  CHECK(hard > 35);
  CHECK(poisson < 10);
  CHECK(none == 0);

  // The same through the meter's stream.
  QualityMeter m(o);
  m.add_target_face(face(c.target, c.face_mask), false);
  m.add_result(c.hard, face(c.target, c.face_mask));
  m.add_result(c.poisson, face(c.target, c.face_mask));
  const QualityReport r = m.finish();
  CHECK(r.seam_visibility == Approx((hard + poisson) / 2));
  CHECK(r.seam_visibility_max == Approx(hard));
  CHECK(r.seam_worst_frame == 0);
}

TEST_CASE("quality: black holes inside the face are counted exactly") {
  const cv::Mat target = skin({120, 150, 200}, 3);
  const cv::Mat mask = ellipse_mask({70, 90});
  cv::Mat dark_target = target.clone();
  cv::rectangle(dark_target, {150, 110, 6, 6}, cv::Scalar(20, 20, 20), cv::FILLED);  // luma < 40: a dark spot of the target
  cv::Mat result = dark_target.clone();
  int k = 0;
  cv::RNG rng(7);
  while (k < 137) {  // K black pixels inside the face, away from the dark spot
    const cv::Point p(rng.uniform(110, 210), rng.uniform(50, 190));
    if (!mask.at<uint8_t>(p) || result.at<cv::Vec3b>(p) == cv::Vec3b(0, 0, 0) || cv::Rect(150, 110, 6, 6).contains(p))
      continue;
    result.at<cv::Vec3b>(p) = rng.uniform(0, 2) ? cv::Vec3b(0, 0, 0) : cv::Vec3b(8, 5, 8);  // "near black": every channel ≤ 8
    ++k;
  }
  cv::rectangle(result, {150, 110, 6, 6}, cv::Scalar(0, 0, 0), cv::FILLED);  // black where the target is dark: no hole
  result.at<cv::Vec3b>(5, 5) = cv::Vec3b(0, 0, 0);                               // outside the face: not counted
  result.at<cv::Vec3b>(60, 160) = cv::Vec3b(9, 0, 0);                            // one channel above 8: not counted
  CHECK(QualityMeter::count_uncovered(result, dark_target, mask) == 137);

  QualityOptions o;
  o.flicker = false;
  QualityMeter m(o);
  m.add_result(result, face(dark_target, mask));
  m.add_result(dark_target, face(dark_target, mask));
  const QualityReport r = m.finish();
  CHECK(r.uncovered_total == 137);
  CHECK(r.uncovered_max == 137);
  CHECK(r.uncovered_worst_frame == 0);
  CHECK(r.uncovered_per_frame == Approx(137 / 2.0));
  const cv::Mat drawn = m.draw(result, face(dark_target, mask));
  cv::Mat cyan;
  cv::inRange(drawn, cv::Scalar(255, 255, 0), cv::Scalar(255, 255, 0), cyan);
  CHECK(cv::countNonZero(cyan) == 137);  // eval --debug marks exactly the holes
}

TEST_CASE("quality: a colour present in neither input is an artefact, in one it is not") {
  const cv::Mat mask = ellipse_mask({70, 90});
  const cv::Vec3b skin_colour(130, 160, 210), source_colour(200, 80, 60), alien(0, 255, 0);
  cv::Mat target(kSize, CV_8UC3, cv::Scalar(skin_colour)), source(kSize, CV_8UC3, cv::Scalar(skin_colour));
  cv::rectangle(source, {140, 100, 20, 20}, cv::Scalar(source_colour), cv::FILLED);  // a patch of the source's own
  cv::Mat result = target.clone();
  cv::rectangle(result, {150, 60, 10, 5}, cv::Scalar(alien), cv::FILLED);            // 50 px of a colour of no input
  cv::rectangle(result, {150, 150, 6, 5}, cv::Scalar(source_colour), cv::FILLED);    // 30 px of the source's colour
  cv::rectangle(result, {0, 0, 10, 10}, cv::Scalar(alien), cv::FILLED);              // outside the face: not counted

  QualityOptions o;
  o.flicker = false;
  QualityMeter both(o), target_only(o);
  both.add_source_face(face(source, mask), false);
  for (QualityMeter* m : {&both, &target_only}) {
    m->add_target_face(face(target, mask), false);
    m->add_result(result, face(target, mask));
  }
  const QualityReport b = both.finish(), t = target_only.finish();
  CHECK(b.source_colours);
  CHECK(b.artefacts_total == 50);
  CHECK_FALSE(t.source_colours);
  CHECK(t.artefacts_total == 80);  // the source's colour is foreign to the target alone
  CHECK(b.artefacts_worst_frame == 0);
  // eval --debug marks them: artefacts magenta, the rest untouched.
  const cv::Mat drawn = both.draw(result, face(target, mask));
  CHECK(drawn.at<cv::Vec3b>(62, 155) == cv::Vec3b(255, 0, 255));
  CHECK(drawn.at<cv::Vec3b>(152, 152) == source_colour);
  CHECK(drawn.at<cv::Vec3b>(5, 5) == alien);

  // One bin off a present colour is still present (the histograms are dilated by one bin).
  QualityMeter near(o);
  near.add_target_face(face(target, mask), false);
  cv::Mat close = target.clone();
  cv::rectangle(close, {150, 60, 10, 5}, cv::Scalar(skin_colour + cv::Vec3b(12, 12, 12)), cv::FILLED);
  near.add_result(close, face(target, mask));
  CHECK(near.finish().artefacts_total == 0);
}

TEST_CASE("quality: background PSNR is capped when the outside is untouched, finite otherwise") {
  const Composites c = composites();
  QualityOptions o;
  o.flicker = false;
  QualityMeter m(o);
  m.add_result(c.hard, face(c.target, c.face_mask));    // changes inside the face only
  m.add_result(c.target, face(c.target, cv::Mat()));    // no face: the whole frame is background
  QualityReport r = m.finish();
  CHECK(r.psnr_background == 100);
  CHECK(r.psnr_background_min == 100);
  CHECK(r.face_frames == 1);
  CHECK(r.psnr_face < 40);

  cv::Mat touched = c.hard.clone();
  cv::rectangle(touched, {0, 0, 40, 40}, cv::Scalar(0, 0, 0), cv::FILLED);
  m.add_result(touched, face(c.target, c.face_mask));
  r = m.finish();
  CHECK(r.psnr_background < 40);
  CHECK(r.psnr_background_min < r.psnr_background);
  CHECK(r.psnr_background_worst_frame == 2);
  const nlohmann::json j = to_json(r);
  CHECK(j.at("flicker").is_null());  // flicker off: NaN, written as null
  CHECK(j.at("psnr_background").at("worst_frame") == 2);
  CHECK_FALSE(j.at("identity").at("available").get<bool>());
  CHECK(j.at("identity").at("note") == "no face descriptor network");
}

TEST_CASE("quality: flicker as FaceFlickerMeter measures it, 1 for the target itself") {
  const cv::Mat mask = ellipse_mask({70, 90});
  QualityMeter m;
  for (int t = 0; t < 4; ++t) {
    cv::Mat target = skin({120, 150, 200}, 10 + static_cast<uint64_t>(t));
    m.add_target_face(face(target, mask), false);
    m.add_result(target, face(target, mask));
  }
  const QualityReport r = m.finish();
  CHECK(r.frames == 4);
  CHECK(r.flicker == Approx(1.0));
  CHECK(r.psnr_face == 100);
  CHECK(r.seam_visibility == 0);
  CHECK(r.artefacts_total == 0);
  CHECK(r.uncovered_total == 0);
}

TEST_CASE("quality: reference frames are spread evenly over the tracked frames") {
  Track track;
  track.frames.resize(100);
  for (size_t t = 10; t < 90; ++t) track.frames[t].tracked = true;
  const std::vector<size_t> r = reference_frames(track, 4);
  CHECK(r == std::vector<size_t>{20, 40, 60, 80});  // centres of four equal parts of 10 … 89
  track.frames.assign(3, FaceState{});
  track.frames[1].tracked = true;
  CHECK(reference_frames(track, 10) == std::vector<size_t>{1});
  CHECK(reference_frames(track, 0).empty());
}

TEST_CASE("quality: black in the target's eyes and open mouth is the source's pupils, not a hole") {
  const cv::Mat target = skin({120, 150, 200}, 3);
  const cv::Mat mask = ellipse_mask({70, 90});
  // Landmarks of a face centred in the ellipse: eyes 36–41 / 42–47 (30 px wide), inner lips 60–67.
  std::array<cv::Point2f, 68> lm{};
  for (auto& p : lm) p = {kCentre.x * 1.0f, kCentre.y * 1.0f};
  for (int e = 0; e < 2; ++e)
    for (int i = 0; i < 6; ++i)
      lm[static_cast<size_t>(36 + 6 * e + i)] = {kCentre.x + (e ? 30.f : -30.f) + 15.f * std::cos(1.047f * i),
                                                  kCentre.y - 30.f + 6.f * std::sin(1.047f * i)};
  for (int i = 0; i < 8; ++i)
    lm[static_cast<size_t>(60 + i)] = {kCentre.x + 12.f * std::cos(0.785f * i), kCentre.y + 40.f + 5.f * std::sin(0.785f * i)};
  FaceFrame f = face(target, mask);
  f.landmarks = lm;
  cv::Mat result = target.clone();
  cv::circle(result, {kCentre.x - 30, kCentre.y - 30}, 5, cv::Scalar(0, 0, 0), cv::FILLED);  // a pupil
  cv::circle(result, {kCentre.x + 36, kCentre.y - 28}, 4, cv::Scalar(3, 3, 3), cv::FILLED);  // one off-centre
  cv::rectangle(result, {kCentre.x - 10, kCentre.y + 38, 20, 5}, cv::Scalar(0, 0, 0), cv::FILLED);  // open mouth
  cv::rectangle(result, {kCentre.x - 40, kCentre.y + 10, 6, 6}, cv::Scalar(0, 0, 0), cv::FILLED);  // a real hole, on a cheek
  const cv::Mat zone = QualityMeter::hole_zone(mask, lm);
  CHECK(QualityMeter::count_uncovered(result, target, zone) == 36);
  CHECK(QualityMeter::count_uncovered(result, target, mask) > 36 + 100);  // without landmarks all of it counts
  CHECK(cv::countNonZero(QualityMeter::hole_zone(mask, std::nullopt) != mask) == 0);
  QualityOptions o;
  o.flicker = false;
  QualityMeter m(o);
  m.add_result(result, f);
  CHECK(m.finish().uncovered_total == 36);
}
