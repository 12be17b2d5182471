// libFuzzer target: the face model file (FaceModel::load, pipeline/model/model_file.cpp).
// Input byte 0 picks how the rest is used: even = the whole file as is (magic,
// version, sizes, hash); odd = the payload only, wrapped in a valid header
// with the right XXH64, so mutations get past the content hash into the JSON
// header and the arrays.
#include <xxhash.h>

#include <cmath>
#include <cstring>

#include "fuzz/fuzz_util.h"
#include "pipeline/model/model.h"

using namespace facebooth;
using fuzz::require;

namespace {

std::string wrap(std::string_view payload) {
  std::string f("FBMODEL\0", 8);
  const uint32_t version = FaceModel::kFileVersion;
  const uint64_t size = payload.size(), hash = XXH64(payload.data(), payload.size(), 0);
  f.append(reinterpret_cast<const char*>(&version), 4);
  f.append(reinterpret_cast<const char*>(&size), 8);
  f.append(reinterpret_cast<const char*>(&hash), 8);
  f.append(payload);
  return f;
}

void check(const FaceModel& m) {
  const int n = m.vertex_count();
  require(n > 0, "vertex count > 0");
  auto in = [n](int32_t v) { return v >= 0 && v < n; };
  const Topology& t = m.topology();
  for (const auto& tri : t.triangles)
    for (int32_t v : tri) require(in(v), "triangle index < vertex count");
  for (int32_t v : t.landmarks) require(in(v), "landmark index < vertex count");
  for (int32_t v : t.inner_lip_loop) require(in(v), "inner-lip index < vertex count");
  for (int32_t v : t.boundary_loop) require(in(v), "boundary index < vertex count");
  for (int32_t v : t.hole_centres) require(in(v), "hole centre < vertex count");
  for (const auto& [name, vs] : t.regions)
    for (int32_t v : vs) require(in(v), "region index < vertex count");
  require(t.lower_lip_centre == -1 || in(t.lower_lip_centre), "lower-lip centre < vertex count");
  for (Attribute a : {Attribute::Identity, Attribute::Expression, Attribute::Viseme}) {
    require(m.rank(a) > 0, "every rank > 0");
  }
  // What every user of a model does first: the mean face.
  const Eigen::VectorXf f = m.face(Weights{m.mean_weights(Attribute::Identity), m.mean_weights(Attribute::Expression),
                                           m.mean_weights(Attribute::Viseme)});
  require(f.size() == 3 * n, "face() has 3 coordinates per vertex");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  std::string_view in(reinterpret_cast<const char*>(data) + 1, size - 1);
  const std::string bytes = (data[0] & 1) ? wrap(in) : std::string(in);
  const std::string path = fuzz::write_scratch("model.fbm", bytes);
  fuzz::expect_names(path, [&] { check(FaceModel::load(path)); });
  return 0;
}
