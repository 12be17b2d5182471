// Track files and key-frame files: round trip, model hash, bad inputs.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "pipeline/common/error.h"
#include "pipeline/track/track.h"

using namespace facebooth;
namespace fs = std::filesystem;

namespace {
const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}
std::string tmp(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / "facebooth-test-track";
  fs::create_directories(d);
  return (d / name).string();
}
void write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

Track sample_track() {
  Track t;
  t.model_hash = model().hash();
  t.width = 320;
  t.height = 240;
  t.fps = 25;
  t.identity = model().mean_weights(Attribute::Identity);
  t.identity_offsets = Eigen::Matrix3Xf::Constant(3, model().vertex_count(), 0.25f);
  for (int f = 0; f < 3; ++f) {
    FaceState s;
    s.tracked = f != 1;
    s.confidence = 0.5f + 0.1f * f;
    s.pose = Pose::frontal(2.0 + f, {100.0 + f, 80.0});
    s.expr = model().mean_weights(Attribute::Expression);
    s.vis = model().mean_weights(Attribute::Viseme);
    for (int i = 0; i < 68; ++i) s.landmarks.pt[i] = {static_cast<float>(i) + 0.25f, 2.5f * f};
    s.landmark_error_iod = 0.02;
    t.frames.push_back(s);
    t.pts_us.push_back(f * 40000);
  }
  return t;
}
}  // namespace

TEST_CASE("a track file round-trips and carries the model hash") {
  const Track t = sample_track();
  const std::string p = tmp("rt.track");
  t.save(p);
  const Track u = Track::load(p, &model());
  REQUIRE(u.frames.size() == 3);
  CHECK(u.model_hash == t.model_hash);
  CHECK(u.fps == 25);
  CHECK_FALSE(u.frames[1].tracked);
  CHECK(u.frames[2].pose.s == Approx(4.0));
  CHECK(u.frames[2].pose.t.x() == Approx(102.0));
  CHECK((u.frames[0].pose.R - t.frames[0].pose.R).norm() < 1e-12);
  CHECK(u.frames[2].landmarks.pt[10].x == Approx(10.25f));
  CHECK(u.pts_us[2] == 80000);
  CHECK((u.identity_offsets - t.identity_offsets).norm() < 1e-6);
  // Same vertices from the loaded track as from the original.
  CHECK((u.vertices_2d(model(), 2) - t.vertices_2d(model(), 2)).norm() < 1e-3);
}

TEST_CASE("a track made with another model, or a bad file, is one Error naming the file") {
  Track t = sample_track();
  t.model_hash = "0123456789abcdef";
  const std::string p = tmp("other.track");
  t.save(p);
  CHECK_THROWS_WITH(Track::load(p, &model()), Catch::Contains(p) && Catch::Contains("0123456789abcdef"));
  CHECK_NOTHROW(Track::load(p));  // without a model there is nothing to compare

  const std::string bad = tmp("bad.track");
  write(bad, "{\"format\":\"something-else\"}");
  CHECK_THROWS_WITH(Track::load(bad), Catch::Contains(bad) && Catch::Contains("not a facebooth track"));
  write(bad, "not json at all");
  CHECK_THROWS_WITH(Track::load(bad), Catch::Contains(bad) && Catch::Contains("JSON"));
  write(bad, "{\"format\":\"facebooth-track\",\"version\":99}");
  CHECK_THROWS_WITH(Track::load(bad), Catch::Contains("newer"));
  write(bad, "{\"format\":\"facebooth-track\",\"version\":1,\"model_hash\":\"x\"}");
  CHECK_THROWS_WITH(Track::load(bad), Catch::Contains(bad) && Catch::Contains("malformed"));
  CHECK_THROWS_WITH(Track::load(tmp("missing.track")), Catch::Contains("cannot open"));
}

TEST_CASE("key-frame files: 68 points per frame, errors name the file") {
  const std::string p = tmp("keys.json");
  std::string pts = "[";
  for (int i = 0; i < 68; ++i) pts += (i ? "," : "") + std::string("[") + std::to_string(i) + ".5, 7]";
  pts += "]";
  write(p, "{\"keyframes\":[{\"frame\":4,\"landmarks\":" + pts + "}]}");
  const std::vector<Keyframe> k = load_keyframes(p);
  REQUIRE(k.size() == 1);
  CHECK(k[0].frame == 4);
  CHECK(k[0].landmarks[67].x == Approx(67.5f));
  write(p, "{\"keyframes\":[{\"frame\":4,\"landmarks\":[[1,2]]}]}");
  CHECK_THROWS_WITH(load_keyframes(p), Catch::Contains(p) && Catch::Contains("68"));
  write(p, "[1,2,3]");
  CHECK_THROWS_WITH(load_keyframes(p), Catch::Contains(p));
}
