// The parse figures of evaluate_result (parse_figures.h) on composites of
// the shared clips (registered only when ../shared exists), made here by
// replay(): lwbsza's grey fringe pasted onto vr_4's forehead by the composite
// without the parse (--parse off) and kept out by the one with it, at named
// frames, as they look (frames looked at: the fringe covers vr_4's forehead
// in every frame of the parse-off result; the parse-on one shows her own
// forehead, a grey smudge left over the brows). Tracks both clips and runs
// two replays: a couple of minutes on the 2-core machine.
#include <catch2/catch.hpp>

#include <cstdio>
#include <filesystem>
#include <string>

#include <unistd.h>

#include "pipeline/quality/quality.h"
#include "pipeline/replay/replay.h"

using namespace facebooth;
namespace fs = std::filesystem;

namespace {

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}
std::string media(const std::string& name) { return std::string(FACEBOOTH_SHARED_DIR) + "/media/" + name; }

struct TempDir {
  fs::path p = fs::temp_directory_path() / ("fb_quality_parse_" + std::to_string(::getpid()));
  TempDir() { fs::create_directories(p); }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(p, ec);
  }
};

const ParseFigures::Frame& frame(const QualityReport& r, int64_t k) {
  for (const auto& f : r.parse.per_frame)
    if (f.index == k) return f;
  FAIL("frame " << k << " was not measured");
  return r.parse.per_frame.front();
}

}  // namespace

TEST_CASE("parse figures on lwbsza into vr_4: the fringe of the composite without the parse is seen, not with it", "[shared]") {
  TempDir dir;
  const LandmarkDetector detector(FACEBOOTH_DLIB_LANDMARKS);
  TrackedClip source = load_source(media("clip_grid_lwbsza_olderwoman_bluebg_talking_lowres.mpg"), model(), detector, nullptr, true);
  TrackedClip target = load_target(media("clip_vr_4_woman_bluebg_talking.mp4"), model(), detector, true);
  auto composite = [&](bool parse) {
    ReplayOptions o;
    o.quiet = true;
    o.parse = parse;
    const std::string out = (dir.p / (parse ? "on.mp4" : "off.mp4")).string();
    replay(source, target, out, o, model());
    QualityOptions q;
    q.identity_stride = 0;
    q.flicker = false;
    const QualityClip t{target.video, &target.track, nullptr, std::nullopt};
    const QualityClip s{source.video, &source.track, nullptr, std::nullopt};
    return evaluate_result(out, t, &s, model(), nullptr, q);
  };
  const QualityReport off = composite(false), on = composite(true);
  REQUIRE(off.parse.available);
  REQUIRE(on.parse.available);
  for (int64_t k : {24, 44, 100, 154}) {
    const auto& a = frame(off, k);
    const auto& b = frame(on, k);
    std::printf("lwbsza -> vr_4 frame %lld: source hair off %.4f (%lld px), on %.4f (%lld px); specks off %lld, on %lld\n",
                static_cast<long long>(k), a.source_hair, static_cast<long long>(a.source_hair_px), b.source_hair,
                static_cast<long long>(b.source_hair_px), static_cast<long long>(a.specks), static_cast<long long>(b.specks));
    CHECK(a.source_hair > 0.07);
    CHECK(b.source_hair < 0.03);
  }
  CHECK(off.parse.source_hair.faulty_frames >= 0.9 * static_cast<double>(off.parse.source_hair.frames));
  CHECK(on.parse.source_hair.faulty_frames == 0);
  CHECK(on.parse.source_hair.mean < 0.3 * off.parse.source_hair.mean);
}
