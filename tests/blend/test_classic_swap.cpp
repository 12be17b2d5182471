// On generated frames of a real face (fixtures): comparator (c), temporal
// flicker, and blend_frame with the model mesh fitted to the face.
#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "blend_test_util.h"
#include "fixtures/fixtures.h"
#include "pipeline/blend/blend.h"
#include "pipeline/blend/face_flicker.h"
#include "pipeline/common/error.h"

using namespace facebooth;
using facebooth::fixtures::Points68;

namespace {

LandmarkDetector& detector() {
  static LandmarkDetector d(FACEBOOTH_DLIB_LANDMARKS);
  return d;
}

fixtures::FixtureSpec spec() {
  fixtures::FixtureSpec s;
  s.photo = std::string(FACEBOOTH_CACHE_DIR) + "/photos/astronaut.png";
  if (!std::filesystem::is_regular_file(s.photo)) FAIL(s.photo << " is missing: run scripts/setup");
  return s;
}

const fixtures::FaceRig& rig() {
  static const fixtures::FaceRig r(spec(), detector());
  return r;
}

void debug_png(const std::string& name, const cv::Mat& img) {
  if (const char* dir = std::getenv("FACEBOOTH_BLEND_DEBUG_DIR")) cv::imwrite(std::string(dir) + "/" + name, img);
}

// The default mesh fitted to 68 image points (pose + all attributes), every vertex projected.
Eigen::Matrix2Xf fitted_mesh(const Points68& lm) {
  const FaceModel& m = fbblend::default_model();
  const std::vector<int32_t> ids(m.topology().landmarks.begin(), m.topology().landmarks.end());
  Eigen::Matrix2Xd markers(2, 68);
  for (int i = 0; i < 68; ++i) markers.col(i) = Eigen::Vector2d(lm[static_cast<size_t>(i)].x, lm[static_cast<size_t>(i)].y);
  const MarkerFit fit = fit_markers(m, ids, markers);
  std::vector<int32_t> all(static_cast<size_t>(m.vertex_count()));
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int32_t>(i);
  return project(fit.pose, m.face(fit.weights), all).cast<float>();
}

// A 12-frame fixture, its face masks, and two "outputs": per-frame brightness
// noise (σ 8 levels) and a constant +12 offset.
struct FlickerInputs {
  fixtures::Sequence seq;
  std::vector<cv::Mat> masks, noisy, offset;
};
FlickerInputs flicker_inputs() {
  fixtures::FixtureSpec s = spec();
  s.frames = 12;
  FlickerInputs f{fixtures::generate(s, detector()), {}, {}, {}};
  std::mt19937 rng(5);
  std::normal_distribution<double> brightness(0, 8);
  for (size_t t = 0; t < f.seq.images.size(); ++t) {
    f.masks.push_back(landmark_hull_mask(f.seq.images[t].size(), f.seq.truth[t].landmarks));
    cv::Mat n, o;
    f.seq.images[t].convertTo(n, -1, 1, brightness(rng));
    f.seq.images[t].convertTo(o, -1, 1, 12);
    f.noisy.push_back(n);
    f.offset.push_back(o);
  }
  return f;
}

}  // namespace

TEST_CASE("classic swap of the same face between two poses matches the target inside the hull") {
  Points68 lm_s, lm_t;
  // Same mouth state: the mouth opening is drawn fresh per frame, not warped, so it could not match.
  const cv::Mat source = rig().render({4.0, {5, -3}, 1.04}, 0.4, &lm_s);
  const cv::Mat target = rig().render({-3.0, {-4, 2}, 0.97}, 0.4, &lm_t);
  const cv::Mat hull = landmark_hull_mask(target.size(), lm_t);
  const cv::Mat swapped = classic_swap(source, lm_s, target, lm_t);
  cv::Mat brighter;
  source.convertTo(brighter, -1, 1, 25);  // a source 25 levels brighter: Poisson cloning removes the offset
  const cv::Mat swapped_bright = classic_swap(brighter, lm_s, target, lm_t);
  const double p_swap = psnr_inside(swapped, target, hull), p_raw = psnr_inside(source, target, hull);
  const double p_bright = psnr_inside(swapped_bright, target, hull);
  INFO("PSNR in the hull (" << cv::countNonZero(hull) << " px): swap " << p_swap << " dB, brighter source swapped "
       << p_bright << " dB, unwarped source " << p_raw << " dB");
  CHECK(p_swap >= 25);
  CHECK(p_bright >= 25);
  CHECK(p_raw < p_swap - 5);
  cv::Mat outside_diff;
  cv::absdiff(swapped_bright, target, outside_diff);
  cv::cvtColor(outside_diff, outside_diff, cv::COLOR_BGR2GRAY);
  outside_diff.setTo(0, hull);
  CHECK(cv::countNonZero(outside_diff) == 0);
  debug_png("classic_swap.png", swapped_bright);
}

TEST_CASE("temporal flicker: the target is 1, per-frame brightness noise is > 1.5, a constant offset about 1") {
  const FlickerInputs in = flicker_inputs();
  const fixtures::Sequence& seq = in.seq;
  const std::vector<cv::Mat>&masks = in.masks, &noisy = in.noisy, &offset = in.offset;
  const double self = temporal_flicker(seq.images, seq.images, masks);
  const double flicker = temporal_flicker(noisy, seq.images, masks);
  const double steady = temporal_flicker(offset, seq.images, masks);
  const double whole = temporal_flicker(noisy, seq.images, {});
  INFO("flicker: target " << self << ", brightness noise " << flicker << " (whole frame " << whole << "), constant +12 " << steady);
  CHECK(self == Approx(1).margin(0.01));
  CHECK(flicker > 1.5);
  CHECK(whole > 1.5);
  CHECK(steady == Approx(1).margin(0.15));
  // The streaming meter, three methods at once, gives the same numbers.
  FlickerMeter meter(3);
  for (size_t t = 0; t < seq.images.size(); ++t) meter.add(seq.images[t], {seq.images[t], noisy[t], offset[t]}, masks[t]);
  CHECK(meter.frames() == 12);
  CHECK(meter.flicker(0) == Approx(self).epsilon(1e-12));
  CHECK(meter.flicker(1) == Approx(flicker).epsilon(1e-12));
  CHECK(meter.flicker(2) == Approx(steady).epsilon(1e-12));
  CHECK_THROWS_AS(meter.flicker(3), Error);
  CHECK_THROWS_AS(meter.add(seq.images[0], {seq.images[0]}, masks[0]), Error);
  // The worst frame: one frame of the target brightened by 40 inside the mask
  // is where the flicker is (the step into it or out of it).
  FlickerMeter one(1);
  CHECK(one.worst_frame() == -1);
  for (size_t t = 0; t < seq.images.size(); ++t) {
    cv::Mat x = seq.images[t].clone();
    if (t == 7) cv::add(x, cv::Scalar(40, 40, 40), x, masks[t]);
    one.add(seq.images[t], {x}, masks[t]);
  }
  INFO("worst flicker frame " << one.worst_frame());
  CHECK((one.worst_frame() == 7 || one.worst_frame() == 8));
  CHECK_THROWS_AS(one.worst_frame(1), Error);
}

// `frame` in the middle of a grey canvas `border` px wider on every side.
cv::Mat framed(const cv::Mat& frame, int border, int type) {
  cv::Mat out;
  cv::copyMakeBorder(frame, out, border, border, border, border, cv::BORDER_CONSTANT,
                     type == CV_8U ? cv::Scalar(0) : cv::Scalar(90, 100, 110));
  return out;
}

TEST_CASE("face flicker: the target is 1, brightness noise > 1.5, an offset about 1, the frame around the face changes nothing") {
  const FlickerInputs in = flicker_inputs();
  const fixtures::Sequence& seq = in.seq;
  const std::vector<cv::Mat>&masks = in.masks, &noisy = in.noisy, &offset = in.offset;
  FaceFlickerMeter meter(3);
  for (size_t t = 0; t < seq.images.size(); ++t) meter.add(seq.images[t], {seq.images[t], noisy[t], offset[t]}, masks[t]);
  // The same frames inside a canvas 600 px wider on each side (a face in a
  // far larger frame): the same crops, so the same figures.
  FaceFlickerMeter big(3);
  for (size_t t = 0; t < seq.images.size(); ++t)
    big.add(framed(seq.images[t], 600, CV_8UC3),
            {framed(seq.images[t], 600, CV_8UC3), framed(noisy[t], 600, CV_8UC3), framed(offset[t], 600, CV_8UC3)},
            framed(masks[t], 600, CV_8U));
  // The whole-frame measure at half size (what replay measured before), and
  // the crop's on the same half-size frames unscaled: the crop alone (the
  // flow computed on the face's neighbourhood) changes the figure little.
  FlickerMeter half(3);
  FaceFlickerMeter half_crop(3, 100000);
  for (size_t t = 0; t < seq.images.size(); ++t) {
    auto h = [](const cv::Mat& m, int interpolation) {
      cv::Mat r;
      cv::resize(m, r, m.size() / 2, 0, 0, interpolation);
      return r;
    };
    const std::vector<cv::Mat> outs = {h(seq.images[t], cv::INTER_AREA), h(noisy[t], cv::INTER_AREA),
                                       h(offset[t], cv::INTER_AREA)};
    half.add(h(seq.images[t], cv::INTER_AREA), outs, h(masks[t], cv::INTER_NEAREST));
    half_crop.add(h(seq.images[t], cv::INTER_AREA), outs, h(masks[t], cv::INTER_NEAREST));
  }
  INFO("face flicker: target " << meter.flicker(0) << ", noise " << meter.flicker(1) << ", offset " << meter.flicker(2)
                               << "; half-size frame: " << half.flicker(0) << ", " << half.flicker(1) << ", "
                               << half.flicker(2) << "; its crop: " << half_crop.flicker(1) << ", "
                               << half_crop.flicker(2) << "; frame " << seq.images[0].cols << "x" << seq.images[0].rows);
  CHECK(meter.frames() == 12);
  CHECK(meter.flicker(0) == Approx(1).epsilon(1e-12));
  CHECK(meter.flicker(1) > 1.5);
  CHECK(meter.flicker(2) == Approx(1).margin(0.15));
  // The scale is part of the figure (the target's own step is measured at
  // it too): at the face's scale (here the full 320 px frame: its face is
  // under 160 px) noise of σ = 8 stands out more than at half size; on the
  // same half-size frames the crop's figure is the whole frame's within 5 %.
  CHECK(meter.flicker(1) > half.flicker(1));
  CHECK(half_crop.flicker(0) == Approx(1).epsilon(1e-12));
  CHECK(half_crop.flicker(1) == Approx(half.flicker(1)).epsilon(0.05));
  CHECK(half_crop.flicker(2) == Approx(half.flicker(2)).epsilon(0.05));
  for (int i = 0; i < 3; ++i) CHECK(big.flicker(i) == Approx(meter.flicker(i)).epsilon(1e-9));
  CHECK_THROWS_AS(meter.flicker(3), Error);
  CHECK_THROWS_AS(meter.add(seq.images[0], {seq.images[0]}, masks[0]), Error);          // one output for three
  CHECK_THROWS_AS(meter.add(seq.images[0], {seq.images[0], noisy[0], offset[0]}, {}), Error);  // a mask is required
  CHECK_THROWS_AS(FaceFlickerMeter(1, 8), Error);
  // A frame brightened inside the face is the worst; a frame without a face
  // (all-zero mask) between two with one: the step onto the face after the
  // gap is measured, not skipped.
  FaceFlickerMeter one(1), gap(1);
  CHECK(one.worst_frame() == -1);
  const cv::Mat none = cv::Mat::zeros(masks[0].size(), CV_8U);
  for (size_t t = 0; t < seq.images.size(); ++t) {
    cv::Mat x = seq.images[t].clone();
    if (t == 7) cv::add(x, cv::Scalar(40, 40, 40), x, masks[t]);
    one.add(seq.images[t], {x}, masks[t]);
    cv::Mat g = seq.images[t].clone();
    if (t != 5) cv::add(g, cv::Scalar(30, 30, 30), g, masks[t]);  // the face replaced, except in frame 5 (lost)
    gap.add(seq.images[t], {g}, t == 5 ? none : masks[t]);
  }
  INFO("worst flicker frame " << one.worst_frame() << "; after a gap " << gap.worst_frame());
  CHECK((one.worst_frame() == 7 || one.worst_frame() == 8));
  CHECK(gap.worst_frame() == 6);  // the face back after frame 5's gap: the one step that flickers
  CHECK(gap.flicker() > 1.2);
}

TEST_CASE("blend with the mesh fitted to a real face: a lighting change between source and target is blended away") {
  Points68 lm;
  const cv::Mat target = rig().render({2.0, {0, 0}, 1.0}, 0.3, &lm);
  BlendInput in;
  const FaceModel& m = fbblend::default_model();
  in.topology = &m.topology();
  in.xy = fitted_mesh(lm);
  in.source_label.assign(static_cast<size_t>(m.vertex_count()), 1);
  for (int32_t v : m.topology().boundary_loop) in.source_label[static_cast<size_t>(v)] = 0;
  in.target = target;

  in.aligned_source = target.clone();
  const BlendOutput self = blend_frame(in);
  CHECK(cv::countNonZero(self.region) > 5000);
  CHECK(psnr_inside(self.image, target, self.region) >= 40);

  // Another light: 8 % brighter, warmer to one side (a smooth, non-linear change).
  cv::Mat relit = target.clone();
  for (int y = 0; y < relit.rows; ++y)
    for (int x = 0; x < relit.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        const double cast = c == 2 ? 18 + 0.12 * (x - 160) : c == 0 ? -10.0 : 0.0;
        relit.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uint8_t>(1.08 * target.at<cv::Vec3b>(y, x)[c] + cast);
      }
  in.aligned_source = relit;
  BlendOptions additive;  // the paper's membrane: an added cast is what it cancels
  additive.membrane = MembraneKind::Additive;
  const BlendOutput out = blend_frame(in, additive);
  const double p_blend = psnr_inside(out.image, target, out.region), p_raw = psnr_inside(relit, target, out.region);
  const BlendOutput ratio = blend_frame(in);  // the default: a brightness ratio, so an added cast is only mostly cancelled
  const double p_ratio = psnr_inside(ratio.image, target, ratio.region);
  INFO("PSNR inside the blended region (" << cv::countNonZero(out.region) << " px): blended " << p_blend
       << " dB (ratio membrane " << p_ratio << " dB), pasted source " << p_raw << " dB; " << out.seam_vertices
       << " seam vertices");
  CHECK(p_blend >= 30);
  CHECK(p_ratio >= 27);
  CHECK(p_raw < 25);
  debug_png("fitted_target.png", target);
  debug_png("fitted_source.png", relit);
  debug_png("fitted_blend.png", out.image);
  debug_png("fitted_membrane.png", draw_membrane(out));
}
