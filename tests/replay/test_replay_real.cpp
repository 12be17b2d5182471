// Real footage (../shared/media): a different-person pair, d10 (a close-up
// selfie) into vr_4 (a studio clip of another woman).
#include <catch2/catch.hpp>

#include <filesystem>

#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"
#include "tests/fixtures/fixture_test_util.h"

using namespace facebooth;
namespace fs = std::filesystem;

namespace {

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}

std::string media(const std::string& name) { return std::string(FACEBOOTH_SHARED_DIR) + "/media/" + name; }

std::string tmp(const std::string& name) { return fbtest::temp_file("facebooth-test-replay-real", name); }

}  // namespace

// (No ";" in a test name: CMake reads it as a list separator, and ctest ran a
// filter matching nothing — this case passed for a while without running.)
TEST_CASE("real pair d10 -> vr_4: nothing uncovered composited, and the colour transfer shrinks the seam's residual") {
  TrackedClip src = load_source(media("clip_lp_d10_woman_selfie_talking.mp4"), model(), fbtest::detector(), nullptr, true);
  TrackedClip tgt = load_target(media("clip_vr_4_woman_bluebg_talking.mp4"), model(), fbtest::detector(), true);
  ReplayOptions o;
  o.quiet = true;
  o.audio = AudioChoice::None;
  o.flicker = true;
  const ReplayResult on = replay(src, tgt, tmp("d10_vr4.mp4"), o, model());
  o.colour = ColourMode::Off;
  const ReplayResult off = replay(src, tgt, tmp("d10_vr4_off.mp4"), o, model());
  INFO("seam colour difference: colour auto " << on.metrics.at("seam_colour_difference") << ", off "
                                              << off.metrics.at("seam_colour_difference") << "; flicker "
                                              << on.metrics.at("flicker") << " / " << off.metrics.at("flicker"));
  CHECK(on.frames == static_cast<int64_t>(tgt.track.frames.size()));
  CHECK(on.metrics.at("uncovered_composited") == 0);
  CHECK(off.metrics.at("uncovered_composited") == 0);
  CHECK(on.metrics.at("seam_colour_difference") < 0.9 * off.metrics.at("seam_colour_difference"));
  // Features at the target's scale: the two faces' model-space extents are
  // within 5 %, so the selfie's fit is not magnified into the target (measured
  // 1.022: the tracker's fit gives vr_4 a slightly larger face).
  CHECK(on.metrics.at("cover_scale") == Approx(1.0).margin(0.05));
}
