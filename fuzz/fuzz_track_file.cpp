// libFuzzer target: the track file (Track::load, pipeline/track/track_file.cpp),
// read as `facebooth replay` reads a prepared target's target.json: with the
// model (a tiny one built here, so the checks against the model's ranks run)
// when input byte 0 is odd, without one when it is even.
#include <cmath>

#include "fuzz/fuzz_util.h"
#include "fuzz/tiny_model.h"
#include "pipeline/track/track.h"

using namespace facebooth;
using fuzz::require;

namespace {

void check(const Track& t, const FaceModel* model) {
  require(t.width > 0 && t.height > 0, "frame size > 0");
  require(std::isfinite(t.fps) && t.fps >= 0, "fps finite and >= 0");
  require(t.pts_us.size() == t.frames.size(), "one timestamp per frame");
  require(t.identity.allFinite() && t.identity_offsets.allFinite(), "identity finite");
  for (const FaceState& s : t.frames) {
    require(std::isfinite(s.confidence), "confidence finite");
    if (!s.tracked) continue;
    require(std::isfinite(s.pose.s) && s.pose.R.allFinite() && s.pose.t.allFinite(), "pose finite");
    require(s.expr.allFinite() && s.vis.allFinite(), "weights finite");
    for (const auto& p : s.landmarks.pt) require(std::isfinite(p.x) && std::isfinite(p.y), "landmarks finite");
  }
  if (!model) return;
  // What replay does with every tracked frame: the face and its image positions.
  for (size_t i = 0; i < t.frames.size() && i < 4; ++i)
    if (t.frames[i].tracked) require(t.vertices_2d(*model, i).cols() == model->vertex_count(), "vertices_2d size");
  (void)t.neutral_face(*model);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const FaceModel* model = (data[0] & 1) ? &fuzz::tiny_model() : nullptr;
  const std::string path =
      fuzz::write_scratch("target.json", std::string_view(reinterpret_cast<const char*>(data) + 1, size - 1));
  fuzz::expect_names(path, [&] { check(Track::load(path, model), model); });
  return 0;
}
