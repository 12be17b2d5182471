#pragma once
#include <vector>

#include "pipeline/model/model.h"
#include "pipeline/seam/seam.h"

namespace facebooth::test {

// The default model's mean face, frontal (25 px/cm, nose bridge at (320, 200): all of it inside 640²).
struct FaceScene {
  Topology topo;
  Eigen::Matrix3Xf P;   // model-space vertex positions (cm, +y up)
  Eigen::Matrix2Xf xy;  // image positions
  std::vector<int32_t> core;  // default_core(model) less the brows (inside the nose-eye-mouth hull)
  std::vector<int32_t> bar;   // a band across the forehead, above the core, to the mask's edge
  std::vector<float> radius;  // distance from the nose tip in the image plane, 1 at the farthest boundary vertex
};
const FaceScene& face_scene();  // loaded once a process (FaceModel::default_path())

// T frames: target = skin + static texture + noise σ = 1.5; aligned source =
// target + an identity difference that is large in the middle and fades to 0
// at radius 0.7 (slowly breathing in time) + independent noise; with_bar: the
// source is dark (30, 30, 30) on the bar. Everything active; target_hard =
// boundary loop; source_hard = the core.
SeamProblem face_problem(const FaceScene& s, int frames, bool with_bar, uint32_t seed);

// A brute-force check of seam_loops: every loop closed along mesh edges,
// every loop vertex source-labelled, every loop edge with a source triangle
// on one side and no source triangle on the other; loop_edges counts the
// loops' edges, boundary_edges the half-edges of source triangles whose
// opposite triangle is missing or not all source (counted directly).
struct LoopCheck {
  int loops = 0, loop_edges = 0, boundary_edges = 0, bad = 0;
};
LoopCheck check_loops(const Topology& topo, const std::vector<uint8_t>& labels);

}  // namespace facebooth::test
