// libFuzzer target: the hand-written protobuf and JavaScript reading of
// MediaPipe's packed assets (load_canonical_mesh, pipeline/model/mediapipe_mesh.cpp).
// Input: <u16 length><loader .js><u16 length><face_mesh.js><packed .data>, the
// three files of the npm package it reads.
#include "fuzz/fuzz_util.h"
#include "pipeline/model/mediapipe_mesh.h"

using namespace facebooth;
using fuzz::require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string_view in(reinterpret_cast<const char*>(data), size);
  const std::string_view loader = fuzz::take_part(in);
  const std::string_view js = fuzz::take_part(in);
  fuzz::write_scratch("face_mesh_solution_packed_assets_loader.js", loader);
  fuzz::write_scratch("face_mesh.js", js);
  fuzz::write_scratch("face_mesh_solution_packed_assets.data", in);
  try {
    const mediapipe::CanonicalMesh m = mediapipe::load_canonical_mesh(fuzz::scratch_dir());
    for (const auto& t : m.triangles)
      for (int32_t v : t) require(v >= 0 && v < m.vertices.cols(), "triangle index < vertex count");
    for (const auto& [name, pairs] : m.contours)
      for (const auto& p : pairs)
        for (int32_t v : p) require(v >= 0 && v < m.vertices.cols(), "contour index < vertex count");
  } catch (const Error& e) {
    const std::string msg = e.what();
    if (msg.find(fuzz::scratch_dir()) == std::string::npos) fuzz::finding("error names no file: " + msg);
  } catch (const std::exception& e) {
    fuzz::finding(std::string("exception other than facebooth::Error: ") + e.what());
  }
  return 0;
}
