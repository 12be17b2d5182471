// Internal to fb_seam: the Eq. 7–8 energy of a SeamProblem as a flat list of
// weighted edges between vertex-frames (key t·K + i), shared by the min-cut
// (seam_graph.cpp), the comparators and the cost of any labelling.
#pragma once

#include <cstdint>
#include <vector>

#include "pipeline/seam/seam.h"

namespace facebooth::seam_detail {

enum Fixed : uint8_t { kFree = 0, kSource = 1, kTarget = 2 };

struct WeightedEdge {
  int32_t a = 0, b = 0;  // vertex-frame keys t·K + i
  double w = 0;          // cost of cutting it (temporal ones already × λ)
};

struct Energy {
  int frames = 0, vertices = 0;
  std::vector<uint8_t> fixed;      // frames·K: kFree / kSource / kTarget
  std::vector<WeightedEdge> edges;
  double lambda = 0;
  double spatial_sum = 0, temporal_sum = 0;  // Σ W_s, Σ W_t(λ = 1)
};

// Throws Error "seam problem: …" on any inconsistency.
void validate(const SeamProblem& problem);
// Unique normalised (i < j) spatial edges of the problem.
std::vector<std::array<int32_t, 2>> unique_edges(const SeamProblem& problem);
Energy build_energy(const SeamProblem& problem);
// Σ w over edges whose endpoints carry different labels; labels are frames·K flags.
double cut_cost(const Energy& energy, const std::vector<uint8_t>& flat_labels);
// T × K labels ↔ flat, with the fixed labels enforced on the way in.
std::vector<uint8_t> flatten(const Energy& energy, const std::vector<std::vector<uint8_t>>& labels);
std::vector<std::vector<uint8_t>> unflatten(const Energy& energy, const std::vector<uint8_t>& flat);

}  // namespace facebooth::seam_detail
