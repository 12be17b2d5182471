#include "test_face.h"

#include <catch2/catch.hpp>
#include <filesystem>

#include "pipeline/common/error.h"

namespace facebooth::test {

const FaceModel& face_model() {
  static const FaceModel m = [] {
    try {
      return FaceModel::load(FaceModel::default_path());
    } catch (const Error& e) {
      WARN("no built default model (" << e.what() << "): building it from the MediaPipe package");
      const std::string dir = std::string(FACEBOOTH_CACHE_DIR) + "/mediapipe";
      if (!std::filesystem::exists(dir + "/face_mesh_solution_packed_assets.data"))
        FAIL("no MediaPipe package in " << dir << ": run scripts/setup first");
      return FaceModel::build(build_default_scan_set(dir));
    }
  }();
  return m;
}

}  // namespace facebooth::test
