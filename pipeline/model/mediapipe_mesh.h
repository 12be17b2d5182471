// Internal to pipeline/model: reading MediaPipe's canonical face mesh out of
// the npm package @mediapipe/face_mesh (Apache-2.0), as fetched by scripts/setup.
//
// The packed asset file face_mesh_solution_packed_assets.data holds
// geometry_pipeline_metadata_landmarks.binarypb at offsets listed in
// face_mesh_solution_packed_assets_loader.js; that protobuf's canonical mesh
// is 468 vertices (x, y, z, u, v) and triangles. face_mesh.js lists the
// landmark contours (lips, eyes, brows, face oval) as index pairs; they are
// read here so the 68-point correspondence is derived from the package's own
// data. The protobuf wire format is decoded by hand (a few dozen lines: no
// protobuf schema or generator is needed for two fields).
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace facebooth::mediapipe {

struct CanonicalMesh {
  Eigen::Matrix3Xf vertices;                       // 3 × 468, centimetres
  std::vector<std::array<int32_t, 3>> triangles;   // as stored
  // Contour polylines by MediaPipe's names: "lips", "left_eye", "right_eye",
  // "left_eyebrow", "right_eyebrow", "face_oval": lists of (a, b) index pairs.
  std::map<std::string, std::vector<std::array<int32_t, 2>>> contours;
};

CanonicalMesh load_canonical_mesh(const std::string& package_dir);

}  // namespace facebooth::mediapipe
