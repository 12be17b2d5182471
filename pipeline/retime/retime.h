// facebooth retime: Dynamic Time Warping on mouth motion (paper §5, Eq. 6).
//
// Takes: per frame, the 3 × L model-space positions of the inner-lip loop
//   (Topology::inner_lip_loop of f(t), no pose) for the source and the target.
// Guarantees:
//   - Time is each clip's own: frame k of a sequence is at its frame time
//     (RetimeOptions::*_times_s, e.g. a variable-frame-rate clip's
//     presentation times; k / fps when none are given).
//   - retime_cost_matrix(): Eq. 6. m(t) = first-order central differences of
//     the loop vertices in time, per second of the given frame times (per
//     frame without them; one-sided at the ends; centred so a frame's
//     velocity belongs to that frame, not half a frame later); the cost of
//     pairing source t1 with target t2 is Σ_i min_j ‖m_S,i − m_T,j‖ +
//     Σ_i min_j ‖m_S,j − m_T,i‖ (the loops may differ in length).
//   - dtw(): the exact minimum-cost monotonic path from (0, 0) to (n−1, m−1)
//     with steps (1,0), (0,1), (1,1), cost = Σ of the cells on the path. No
//     local slope constraint: the paper's inputs are close in timing, the
//     low-pass removes the stair-steps a free path makes, and a slope limit
//     would forbid real pauses (one actor holds a pose while the other
//     speaks). Ties prefer the diagonal, so flat (still-mouth) stretches map 1:1.
//   - retime(): both sequences are resampled by their frame times (linear
//     interpolation) onto a common base at the higher of the two average
//     rates, DTW runs there on velocities per second, the
//     path is averaged to one value per driving sample, low-passed by a
//     Gaussian of σ = lowpass_sigma_s seconds (extended point-symmetrically
//     at both ends so straight maps, the identity included, pass exactly),
//     read at the driving sequence's frame times, mapped to the other's frame
//     at the matched time and rounded. The smoothed
//     map is non-decreasing, hence so is the rounded one; a step exceeds 2
//     frames only where the smoothed slope exceeds 2 (a warp that fast).
//     Off: one entry per target frame, the source frame at the same time
//     (round(k · source_fps / target_fps) for constant rates), clamped; no
//     DTW, cost 0.
//   - retime_plot(): the paper's Fig. 4 (before / after panels).
// Cost: the cost matrix is O(N_S · N_T · L²) (62 ms CPU for 300 × 300 frames,
//   L = 20); DTW is O(N_S · N_T) time and memory (0.4 ms); bench/bench_align.
// Errors: facebooth::Error "retime: …" for empty sequences, frames whose loop
//   size changes, non-positive fps or σ.
// Thread-safety: pure functions; no state.
#pragma once

#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace facebooth {

enum class RetimeDirection { SourceToTarget, TargetToSource, Off };

struct RetimeOptions {
  RetimeDirection direction = RetimeDirection::SourceToTarget;
  double source_fps = 30, target_fps = 30;
  // Frame times in seconds, one a frame, strictly increasing (the clips'
  // presentation times); empty or unusable: k / fps.
  std::vector<double> source_times_s, target_times_s;
  // 0.1 s (3 frames at 30 fps): wide enough to remove DTW's one- and
  // two-frame stair-steps, narrow enough to follow a syllable (~0.2 s).
  double lowpass_sigma_s = 0.1;
};

struct RetimeMap {
  RetimeDirection direction = RetimeDirection::SourceToTarget;
  // SourceToTarget: one entry per TARGET frame = the source frame shown there (the
  // output keeps the target's length and timing). TargetToSource: one entry per
  // SOURCE frame = the target frame used there. Off: per target frame, identity by time, clamped.
  std::vector<int> map;
  std::vector<double> smooth;            // the low-passed mapping before rounding (same frames as map)
  std::vector<std::pair<int, int>> path; // the raw DTW path (source frame, target frame), original frames
  double cost = 0;                       // total DTW cost along the path (common time base)
  double source_fps = 30, target_fps = 30;
  std::vector<double> source_times_s, target_times_s;  // the frame times used, from each clip's first frame
};

struct DtwPath {
  std::vector<std::pair<int, int>> path;  // (row, column), from (0, 0) to (n−1, m−1)
  double cost = 0;
};
// Exact DTW on a cost matrix (n × m, n, m ≥ 1), see the contract.
DtwPath dtw(const Eigen::MatrixXd& cost);

// Eq. 6 between every source and target frame: N_S × N_T.
// Velocities per second of the frame times when given (one a frame), else per frame.
Eigen::MatrixXd retime_cost_matrix(const std::vector<Eigen::Matrix3Xf>& source_lip,
                                   const std::vector<Eigen::Matrix3Xf>& target_lip,
                                   const std::vector<double>& source_times = {},
                                   const std::vector<double>& target_times = {});

RetimeMap retime(const std::vector<Eigen::Matrix3Xf>& source_lip, const std::vector<Eigen::Matrix3Xf>& target_lip,
                 const RetimeOptions& options);

// The inner-lip loop of a 3K face vector (model space): 3 × L, the input of retime().
Eigen::Matrix3Xf lip_loop(const std::vector<int32_t>& inner_lip_loop, const Eigen::VectorXf& face);

// The paper's Fig. 4: the lower-lip centre vertex's vertical motion for source
// (red) and target (blue) against time in seconds, before (top panel) and
// after (bottom) applying the map. BGR, 960 × 540.
cv::Mat retime_plot(const std::vector<float>& source_lower_lip_y, const std::vector<float>& target_lower_lip_y,
                    const RetimeMap& map);

}  // namespace facebooth
