// Retiming end to end: a fixtures pair (one photo, two takes, a known mouth
// time warp) tracked by fb_track, the tracked lip loops retimed by DTW.
#include <catch2/catch.hpp>
#include <cmath>

#include "../align/test_face.h"
#include "fixtures/fixtures.h"
#include "pipeline/retime/retime.h"
#include "pipeline/track/track.h"
#include "tests/fixtures/fixture_test_util.h"

using namespace facebooth;

TEST_CASE("tracked fixture pair: the mouth time warp is recovered from tracked lip loops") {
  fixtures::FixtureSpec spec;
  spec.photo = fbtest::require_photo("astronaut.png");
  spec.frames = 150;  // 5 s at 30 fps
  spec.seed = 5;
  const double a_s = 0.3;
  const fixtures::Pair pair = fixtures::generate_pair(spec, a_s, fbtest::detector());
  const FaceModel& model = test::face_model();
  auto lips = [&](const fixtures::Sequence& seq, std::vector<float>* lower_y) {
    std::vector<Frame> frames;
    for (size_t k = 0; k < seq.images.size(); ++k)
      frames.push_back({seq.images[k], static_cast<int64_t>(k * 1e6 / spec.fps), static_cast<int64_t>(k)});
    const Track track = track_frames(frames, spec.fps, model, fbtest::detector());
    REQUIRE(track.tracked_count() == frames.size());
    const auto& loop = model.topology().inner_lip_loop;
    const auto centre = std::find(loop.begin(), loop.end(), model.topology().lower_lip_centre) - loop.begin();
    std::vector<Eigen::Matrix3Xf> out;
    for (size_t t = 0; t < frames.size(); ++t) {
      out.push_back(lip_loop(loop, track.face(model, t)));
      lower_y->push_back(out.back()(1, centre));
    }
    return out;
  };
  std::vector<float> sy, ty;
  const auto source = lips(pair.source, &sy), target = lips(pair.target, &ty);
  const RetimeMap r = retime(source, target, {});
  REQUIRE(r.map.size() == target.size());
  int within1 = 0, within2 = 0, identity_within1 = 0;
  for (size_t k = 0; k < r.map.size(); ++k) {
    const double truth = pair.target.truth[k].source_t * spec.fps;
    within1 += std::abs(r.map[k] - truth) <= 1.0;
    within2 += std::abs(r.map[k] - truth) <= 2.0;
    identity_within1 += std::abs(static_cast<double>(k) - truth) <= 1.0;
  }
  const double n = static_cast<double>(r.map.size());
  WARN("tracked pair (warp " << a_s << " s): " << 100 * within1 / n << " % of frames within 1 frame, " << 100 * within2 / n
                             << " % within 2; the identity map: " << 100 * identity_within1 / n << " % within 1");
  CHECK(within1 / n >= 0.8);
  CHECK(within2 / n >= 0.95);
  CHECK(within1 > identity_within1);
  const cv::Mat plot = retime_plot(sy, ty, r);
  CHECK(plot.cols == 960);
}
