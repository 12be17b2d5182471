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

// Online retime: the same Eq. 6 DTW with the target known whole and the
// source's frames pushed one at a time (a take while it records), each
// output frame's source frame final a bounded number of source samples later.
//   - SourceToTarget: the common base is max(the target's average rate,
//     source_fps) — the whole-clip retime takes the source's average rate,
//     known only at the end. The forward DP rows are retime()'s exactly (its
//     resampling, its velocities, Eq. 6, its DTW steps and ties); a row's
//     cells are final once the next source sample is pushed. After each row
//     i, the path is committed up to row i − horizon: the path back from the
//     frontier cell of least cost per path cell, D(i, j) / (i + j + 2), is
//     kept to that row, and the DP from there on is redone so that every
//     later path goes through the last committed cell (a fixed horizon: the
//     committed path is never more than `horizon` base samples behind the
//     newest). finish() ends the path at (n − 1, m − 1) from the last
//     committed cell. A target sample's mean matched source sample is final
//     once the committed path has left its column; the low-pass (retime()'s
//     σ and end mirroring) is read when its support is final; a target
//     frame's source frame (map) then as retime() reads it. With no commit
//     (a take shorter than the horizon) and source_fps = the source's
//     average rate, the map is retime()'s.
//   - Off: the source frame at the target frame's time, final once a source
//     frame at or after that time is pushed.
//   - TargetToSource: not online (the output follows the source's frames,
//     whose count is known only at the end): Error.
// Size: the source's lip loops and times (small), `horizon` + 1 DP rows of
//   the target's base samples. Cost per push: one cost row (m pair costs,
//   O(m · L²)) and horizon · m DP cells.
class OnlineRetime {
 public:
  OnlineRetime(std::vector<Eigen::Matrix3Xf> target_lip, const RetimeOptions& options, double source_fps,
               int horizon);
  // The next source frame: its inner-lip loop and time in seconds (strictly
  // increasing; any origin). Error after finish().
  void push(const Eigen::Matrix3Xf& source_lip, double time_s);
  void finish();  // no more source frames: the whole map
  // Target frames 0 … ready() − 1 have their source frame (source_frame(k)) final.
  size_t ready() const { return ready_; }
  int source_frame(size_t k) const { return map_.map[k]; }
  size_t target_frames() const { return target_times_.size(); }
  size_t pushed() const { return source_times_.size(); }
  // Base samples of the source the committed path trails the newest by (≤ horizon until finish()).
  int lag_samples() const;
  bool finished() const { return finished_; }
  // After finish(): retime()'s fields (map, smooth, path, cost, fps, times);
  // before it: the map and smooth of the ready frames.
  const RetimeMap& map() const { return map_; }

 private:
  void add_base_samples(bool final);
  void add_row(const Eigen::Matrix3Xf& velocity);
  void commit(long column, long keep);
  void recompute_from(long row);
  void advance_ready();
  RetimeOptions options_;
  int horizon_;
  double rate_ = 30;
  bool finished_ = false;
  std::vector<Eigen::Matrix3Xf> source_lip_;  // pushed frames
  std::vector<double> source_times_;          // from the first pushed frame
  std::vector<double> target_times_;
  std::vector<Eigen::Matrix3Xf> target_velocity_;  // on the base
  std::vector<Eigen::Matrix3Xf> source_base_;      // the source resampled on the base
  size_t source_velocities_ = 0;                   // base samples whose velocity made a row
  // DP rows first_row_ … : cumulative cost D and the cell costs.
  long first_row_ = 0;
  std::vector<std::vector<double>> D_, cost_;
  std::vector<std::pair<int, int>> committed_;     // the path so far (base samples)
  std::vector<double> column_sum_, column_count_;  // per target sample: matched source samples
  size_t final_columns_ = 0;                       // columns whose sum is final
  std::vector<double> smooth_;                     // per target sample, low-passed (final ones)
  size_t smooth_final_ = 0;
  size_t ready_ = 0;
  RetimeMap map_;
};

// The inner-lip loop of a 3K face vector (model space): 3 × L, the input of retime().
Eigen::Matrix3Xf lip_loop(const std::vector<int32_t>& inner_lip_loop, const Eigen::VectorXf& face);

// The paper's Fig. 4: the lower-lip centre vertex's vertical motion for source
// (red) and target (blue) against time in seconds, before (top panel) and
// after (bottom) applying the map. BGR, 960 × 540.
cv::Mat retime_plot(const std::vector<float>& source_lower_lip_y, const std::vector<float>& target_lower_lip_y,
                    const RetimeMap& map);

}  // namespace facebooth
