// Internal to pipeline/model: mesh decimation by half-edge collapses
// (OpenMesh's decimater). Collapses only remove vertices — the surviving
// vertices keep their exact positions — so a decimated scan set is a row
// selection of the original scans: the model stays on the real scan data.
// Locked vertices (landmarks, lip loop) and every boundary vertex survive.
// Shortest edges go first, so the result is roughly uniform; collapses that
// would flip a normal by more than 60° are refused.
// Cost: ~0.2 s for 10 k vertices.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>

namespace facebooth {

struct DecimatedMesh {
  std::vector<int32_t> kept;                      // surviving vertices, ascending, input numbering
  std::vector<std::array<int32_t, 3>> triangles;  // in input numbering
};

DecimatedMesh decimate(const Eigen::Matrix3Xf& positions, const std::vector<std::array<int32_t, 3>>& triangles,
                       const std::vector<int32_t>& locked, int target_vertices);

}  // namespace facebooth
