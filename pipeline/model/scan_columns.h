// facebooth model (internal): the last steps both scan-set sources share —
// drawing the sampled identities and laying out the scans as columns.
//
// Offsets are scan columns: 3K floats, x0 y0 z0 x1 y1 z1 … (ScanSet::data's
// layout).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "pipeline/model/model.h"

namespace facebooth {

// Takes: the basis offsets (all the same length), how many identities to make,
//   the seed and a limit on each weight (infinity for none).
// Returns: `count` identity offsets. Offset 0 is zero (the source's own face);
//   offset i ≥ 1 is Σ_k z_ik · basis[k], each z_ik ~ N(0,1) clamped to ±limit,
//   drawn in the order i, k by Box–Muller on mt19937's exactly specified
//   output (so the same draws everywhere, unlike std::normal_distribution).
std::vector<Eigen::VectorXf> sample_identity_offsets(const std::vector<Eigen::VectorXf>& basis, int count,
                                                     uint32_t seed, double limit);

// Takes: a scan set whose counts (vertex_count, n_id, n_expr, n_vis) are set,
//   the base face and one offset per identity, expression and viseme (3K each).
// Returns: the scan set's data: column layout.column(i, e, v) is
//   base + identity[i] + expression[e] + viseme[v], summed in that order.
// Errors: facebooth::Error "scan set: …" when the counts or lengths disagree.
Eigen::MatrixXf scan_columns(const ScanSet& layout, const Eigen::VectorXf& base,
                             const std::vector<Eigen::VectorXf>& identity,
                             const std::vector<Eigen::VectorXf>& expression,
                             const std::vector<Eigen::VectorXf>& viseme);

}  // namespace facebooth
