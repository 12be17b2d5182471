// The parse figures of evaluate_result (parse_figures.h) on composites of
// the shared clips (registered only when ../shared exists), made here by
// replay(): lwbsza's grey fringe pasted onto vr_4's forehead by the composite
// without the parse (--parse off) and kept out by the one with it, at named
// frames, as they look (frames looked at: the fringe covers vr_4's forehead
// in every frame of the parse-off result; the parse-on one shows her own
// forehead, a grey smudge left over the brows). Tracks both clips and runs
// four replays: a few minutes on the 2-core machine. d10 into vr_4 without
// the parse: her brows come out as a dark blob and a pale patch (frames
// 11–15 and 117–122: the right one all but gone) and the tail of vr_4's own
// brow stays by the temple (frames 140–160); with it, fewer frames of each.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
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


// Each clip tracked once for the tests below.
TrackedClip& clip(const std::string& file) {
  static std::map<std::string, TrackedClip> clips;
  auto it = clips.find(file);
  if (it == clips.end()) {
    const LandmarkDetector detector(FACEBOOTH_DLIB_LANDMARKS);
    it = clips.emplace(file, load_target(media(file), model(), detector, true)).first;
  }
  return it->second;
}

QualityReport composite(const TempDir& dir, const std::string& source_file, const std::string& target_file, bool parse) {
  TrackedClip& source = clip(source_file);
  TrackedClip& target = clip(target_file);
  ReplayOptions o;
  o.quiet = true;
  o.parse = parse;
  const std::string out = (dir.p / (std::string(parse ? "on" : "off") + ".mp4")).string();
  replay(source, target, out, o, model());
  QualityOptions q;
  q.identity_stride = 0;
  q.flicker = false;
  const QualityClip t{target.video, &target.track, nullptr, std::nullopt};
  const QualityClip s{source.video, &source.track, nullptr, std::nullopt};
  QualityReport r = evaluate_result(out, t, &s, model(), nullptr, q);
  fs::remove(out);
  REQUIRE(r.parse.available);
  return r;
}

const std::string kLwbsza = "clip_grid_lwbsza_olderwoman_bluebg_talking_lowres.mpg";
const std::string kVr4 = "clip_vr_4_woman_bluebg_talking.mp4";
const std::string kD10 = "clip_lp_d10_woman_selfie_talking.mp4";

}  // namespace

TEST_CASE("parse figures on lwbsza into vr_4: the fringe of the composite without the parse is seen, not with it", "[shared]") {
  TempDir dir;
  const QualityReport off = composite(dir, kLwbsza, kVr4, false), on = composite(dir, kLwbsza, kVr4, true);
  for (int64_t k : {24, 44, 100, 154}) {
    const auto& a = frame(off, k);
    const auto& b = frame(on, k);
    std::printf("lwbsza -> vr_4 frame %lld: source hair off %.4f (%lld px), on %.4f (%lld px); specks off %lld, on %lld; "
                "brows showing on %.3f\n",
                static_cast<long long>(k), a.source_hair, static_cast<long long>(a.source_hair_px), b.source_hair,
                static_cast<long long>(b.source_hair_px), static_cast<long long>(a.specks), static_cast<long long>(b.specks),
                b.brows_showing);
    CHECK(a.source_hair > 0.07);
    CHECK(b.source_hair < 0.03);
    CHECK(b.specks <= 1);
  }
  CHECK(off.parse.source_hair.faulty_frames >= 0.9 * static_cast<double>(off.parse.source_hair.frames));
  CHECK(on.parse.source_hair.faulty_frames == 0);
  CHECK(on.parse.source_hair.mean < 0.3 * off.parse.source_hair.mean);
  CHECK(on.parse.specks.faulty_frames == 0);
  // Her brows lie under the fringe: vr_4's own brows are the face's there,
  // whole and dark (not the fringe's pale tips).
  std::printf("lwbsza -> vr_4 brows missing: off %lld of %lld frames (worst %.3f), on %lld (worst %.3f)\n",
              static_cast<long long>(off.parse.brow_presence.faulty_frames),
              static_cast<long long>(off.parse.brow_presence.frames), off.parse.brow_presence.worst,
              static_cast<long long>(on.parse.brow_presence.faulty_frames), on.parse.brow_presence.worst);
  CHECK(on.parse.brows_showing.faulty_frames == 0);
  CHECK(on.parse.brow_presence.faulty_frames == 0);
}

TEST_CASE("parse figures on d10 into vr_4: the composite without the parse shows patchy brows and the target's, the one with it fewer", "[shared]") {
  TempDir dir;
  const QualityReport off = composite(dir, kD10, kVr4, false);
  const QualityReport on = composite(dir, kD10, kVr4, true);
  for (const auto* r : {&off, &on})
    std::printf("d10 -> vr_4 %s: brows missing in %lld frames (worst %.3f), target brows showing in %lld (worst %.3f), specks %lld\n",
                r == &off ? "--parse off" : "--parse on", static_cast<long long>(r->parse.brow_presence.faulty_frames),
                r->parse.brow_presence.worst, static_cast<long long>(r->parse.brows_showing.faulty_frames),
                r->parse.brows_showing.worst, static_cast<long long>(r->parse.specks.faulty_frames));
  // Measured: missing in 16 frames (worst 0.212) without the parse, 11
  // (0.306) with it; the target's brows showing at worst 0.273 and 0.126,
  // neither over its fault level (0.35). These worst frames are single
  // frames' figures: changes to the parse and the paint elsewhere on the
  // face (the hairline, the brow's end, the membrane's trust, a lash paint
  // tried and dropped) moved the parse's worst "showing" between 0.126 and
  // 0.257, so the checks compare the composite with the parse against the
  // one without it, not against a fixed level.
  CHECK(off.parse.brow_presence.faulty_frames >= 12);
  CHECK(4 * on.parse.brow_presence.faulty_frames <= 3 * off.parse.brow_presence.faulty_frames);
  CHECK(on.parse.brow_presence.worst > off.parse.brow_presence.worst + 0.05);
  CHECK(off.parse.brows_showing.worst > 0.25);
  CHECK(on.parse.brows_showing.worst < off.parse.brows_showing.worst - 0.05);
  CHECK(on.parse.brows_showing.faulty_frames == 0);
  CHECK(on.parse.specks.faulty_frames == 0);
  CHECK(off.parse.source_hair.faulty_frames == 0);  // d10 has no fringe
  // No hole in the new face shows vr_4's own (target_face_inside), with the parse or without.
  std::printf("d10 -> vr_4 target face inside: off max %.4f, on max %.4f\n", off.parse.target_inside.worst,
              on.parse.target_inside.worst);
  CHECK(off.parse.target_inside.faulty_frames == 0);
  CHECK(on.parse.target_inside.faulty_frames == 0);
}
