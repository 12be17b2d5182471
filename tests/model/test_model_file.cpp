// The model file: round trip, determinism, and each kind of bad file.
#include <catch2/catch.hpp>
#include <fstream>
#include <sstream>

#include "model_test_util.h"

using namespace facebooth;
using namespace facebooth::test;

namespace {
std::string read_all(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void write_all(const std::string& p, const std::string& s) { std::ofstream(p, std::ios::binary) << s; }
}  // namespace

TEST_CASE("model file round trip keeps the hash, the faces and the annotations") {
  const FaceModel& m = default_model();
  const std::string p = temp_path("round.fbm");
  m.save(p);
  const FaceModel back = FaceModel::load(p);
  CHECK(back.hash() == m.hash());
  CHECK(back.vertex_count() == m.vertex_count());
  CHECK(back.topology().landmarks == m.topology().landmarks);
  CHECK(back.topology().inner_lip_loop == m.topology().inner_lip_loop);
  CHECK(back.topology().regions == m.topology().regions);
  const Weights w = m.named_weights("4", "surprise", "oo");
  CHECK((back.face(w) - m.face(w)).cwiseAbs().maxCoeff() == 0.0f);
}

TEST_CASE("builds are deterministic: the same inputs give the same hash") {
  const FaceModel again = FaceModel::build(build_default_scan_set(std::string(FACEBOOTH_CACHE_DIR) + "/mediapipe"));
  CHECK(again.hash() == default_model().hash());
  const FaceModel truncated = FaceModel::build(default_scans(), {8, 0, 0});
  CHECK(truncated.hash() != default_model().hash());
}

TEST_CASE("bad model files give one-line errors naming the file") {
  const std::string good = temp_path("good.fbm");
  default_model().save(good);
  const std::string bytes = read_all(good);

  const std::string missing = temp_path("missing.fbm");
  CHECK_THROWS_WITH(FaceModel::load(missing), Catch::StartsWith(missing) && Catch::Contains("does not exist"));

  const std::string empty = temp_path("empty.fbm");
  write_all(empty, "");
  CHECK_THROWS_WITH(FaceModel::load(empty), Catch::StartsWith(empty) && Catch::Contains("empty"));

  const std::string wrong = temp_path("wrong.fbm");
  write_all(wrong, "this is not a model file at all, just some text");
  CHECK_THROWS_WITH(FaceModel::load(wrong), Catch::StartsWith(wrong) && Catch::Contains("not a facebooth model"));

  const std::string truncated = temp_path("truncated.fbm");
  write_all(truncated, bytes.substr(0, bytes.size() / 2));
  CHECK_THROWS_WITH(FaceModel::load(truncated), Catch::StartsWith(truncated) && Catch::Contains("truncated"));

  std::string newer_bytes = bytes;
  newer_bytes[8] = static_cast<char>(FaceModel::kFileVersion + 1);
  const std::string newer = temp_path("newer.fbm");
  write_all(newer, newer_bytes);
  CHECK_THROWS_WITH(FaceModel::load(newer), Catch::StartsWith(newer) && Catch::Contains("newer"));

  std::string flipped = bytes;
  flipped[flipped.size() - 5] ^= 0x40;
  const std::string corrupt = temp_path("corrupt.fbm");
  write_all(corrupt, flipped);
  CHECK_THROWS_WITH(FaceModel::load(corrupt), Catch::StartsWith(corrupt) && Catch::Contains("hash"));
}
