// facebooth model (internal): the boundary loops of a triangle mesh, shared
// by annotate() and the default scan set's forehead rows.
//
// Takes: triangles (consistently wound). Guarantees: every closed boundary
//   loop, each ordered along the triangles' winding (the edge a → b of a
//   triangle whose reverse b → a no triangle has). Errors: facebooth::Error
//   "mesh: …" for a non-manifold or open boundary. Cost: O(triangles log).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace facebooth {

std::vector<std::vector<int32_t>> boundary_loops(const std::vector<std::array<int32_t, 3>>& triangles);

}  // namespace facebooth
