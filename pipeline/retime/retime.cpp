// Retiming (§5): Eq. 6's motion cost, DTW, and the smoothed frame map.
#include "pipeline/retime/retime.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pipeline/common/error.h"

namespace facebooth {

namespace {

using Sequence = std::vector<Eigen::Matrix3Xf>;

void check_sequence(const Sequence& s, const char* what) {
  if (s.empty()) throw Error("retime", std::string(what) + " has no frames");
  for (const auto& f : s)
    if (f.cols() != s.front().cols() || f.cols() == 0)
      throw Error("retime", std::string(what) + " lip loop changes size or is empty");
}

// First-order differences in time, centred (one-sided at the ends), per
// second of `times` (per frame when it is empty).
Sequence velocities(const Sequence& s, const std::vector<double>& times) {
  const size_t n = s.size();
  Sequence m(n, Eigen::Matrix3Xf::Zero(3, s.front().cols()));
  if (n < 2) return m;
  const auto at = [&](size_t i) { return times.empty() ? static_cast<double>(i) : times[i]; };
  const auto diff = [&](size_t a, size_t b) {
    return ((s[b] - s[a]) / static_cast<float>(std::max(at(b) - at(a), 1e-9))).eval();
  };
  m[0] = diff(0, 1);
  m[n - 1] = diff(n - 2, n - 1);
  for (size_t t = 1; t + 1 < n; ++t) m[t] = diff(t - 1, t + 1);
  return m;
}

// A sequence's frame times in seconds from its first frame: the given ones
// when they fit (one a frame, strictly increasing), else k / fps.
std::vector<double> frame_times(size_t n, const std::vector<double>& given, double fps) {
  bool ok = given.size() == n;
  for (size_t i = 1; ok && i < n; ++i) ok = given[i] > given[i - 1] && std::isfinite(given[i]);
  std::vector<double> t(n);
  for (size_t i = 0; i < n; ++i) t[i] = ok ? given[i] - given[0] : static_cast<double>(i) / fps;
  return t;
}

// The fractional frame index at time x (seconds) of a sequence with frame
// times `t` (linear between frames, clamped to the ends).
double index_at(const std::vector<double>& t, double x) {
  if (x <= t.front()) return 0;
  if (x >= t.back()) return static_cast<double>(t.size() - 1);
  const size_t i = static_cast<size_t>(std::upper_bound(t.begin(), t.end(), x) - t.begin()) - 1;
  return static_cast<double>(i) + (x - t[i]) / (t[i + 1] - t[i]);
}

// Eq. 6 for one pair: both directions of the sum of minimum distances.
double pair_cost(const Eigen::Matrix3Xf& a, const Eigen::Matrix3Xf& b, Eigen::VectorXf& row_min, Eigen::VectorXf& col_min) {
  row_min.setConstant(a.cols(), std::numeric_limits<float>::infinity());
  col_min.setConstant(b.cols(), std::numeric_limits<float>::infinity());
  for (Eigen::Index j = 0; j < b.cols(); ++j)
    for (Eigen::Index i = 0; i < a.cols(); ++i) {
      const float d = (a.col(i) - b.col(j)).squaredNorm();
      row_min(i) = std::min(row_min(i), d);
      col_min(j) = std::min(col_min(j), d);
    }
  return static_cast<double>(row_min.cwiseSqrt().sum() + col_min.cwiseSqrt().sum());
}

// Linear interpolation of the sequence (frame times `t`) at times k / rate,
// k = 0 … ⌊t_last·rate⌋.
Sequence resample(const Sequence& s, const std::vector<double>& t, double rate) {
  const auto m = static_cast<size_t>(std::floor(t.back() * rate + 1e-9)) + 1;
  Sequence out(m);
  for (size_t k = 0; k < m; ++k) {
    const double x = index_at(t, static_cast<double>(k) / rate);
    const auto i = static_cast<size_t>(std::floor(x));
    const auto f = static_cast<float>(x - static_cast<double>(i));
    out[k] = i + 1 < s.size() ? ((1 - f) * s[i] + f * s[i + 1]).eval() : s[i];
  }
  return out;
}

// Gaussian low-pass (σ in samples), extended point-symmetrically at both ends:
// straight lines pass unchanged and a non-decreasing input stays non-decreasing.
// One output value at a time (the online retime reads it as its input fills).
struct Lowpass {
  long r = 0;
  std::vector<double> w;
  double wsum = 0;
  bool pass = true;  // σ ≈ 0 or fewer than two samples: the input itself
  Lowpass(size_t n, double sigma) {
    if (sigma < 1e-6 || n < 2) return;
    pass = false;
    r = static_cast<long>(std::ceil(3 * sigma));
    w.resize(static_cast<size_t>(2 * r + 1));
    for (long k = -r; k <= r; ++k) wsum += w[static_cast<size_t>(k + r)] = std::exp(-0.5 * k * k / (sigma * sigma));
  }
  // Output i of f (its whole length n: the ends mirror about f[0] and f[n − 1]).
  double at(const std::vector<double>& f, long i) const {
    if (pass) return f[static_cast<size_t>(i)];
    const auto n = static_cast<long>(f.size());
    auto value = [&](long x) {
      if (x < 0) return 2 * f[0] - f[static_cast<size_t>(std::min(-x, n - 1))];
      if (x >= n) return 2 * f[static_cast<size_t>(n - 1)] - f[static_cast<size_t>(std::max(2 * (n - 1) - x, 0L))];
      return f[static_cast<size_t>(x)];
    };
    double acc = 0;
    for (long k = -r; k <= r; ++k) acc += w[static_cast<size_t>(k + r)] * value(i + k);
    return acc / wsum;
  }
};

std::vector<double> lowpass(const std::vector<double>& f, double sigma) {
  const Lowpass l(f.size(), sigma);
  if (l.pass) return f;
  std::vector<double> out(f.size());
  for (size_t i = 0; i < f.size(); ++i) out[i] = l.at(f, static_cast<long>(i));
  return out;
}

double interpolate(const std::vector<double>& f, double x) {
  x = std::clamp(x, 0.0, static_cast<double>(f.size() - 1));
  const auto i = static_cast<size_t>(std::floor(x));
  if (i + 1 >= f.size()) return f.back();
  const double a = x - static_cast<double>(i);
  return (1 - a) * f[i] + a * f[i + 1];
}

// A sequence's average frame rate from its frame times (fps for fewer than two frames).
double average_rate(const std::vector<double>& t, double fps) {
  return t.size() >= 2 && t.back() > 0 ? static_cast<double>(t.size() - 1) / t.back() : fps;
}

}  // namespace

DtwPath dtw(const Eigen::MatrixXd& c) {
  const Eigen::Index n = c.rows(), m = c.cols();
  if (n == 0 || m == 0) throw Error("retime", "DTW on an empty cost matrix");
  constexpr double kInf = std::numeric_limits<double>::infinity();
  Eigen::MatrixXd D(n, m);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < m; ++j) {
      double best = i == 0 && j == 0 ? 0 : kInf;
      if (i > 0 && j > 0) best = std::min(best, D(i - 1, j - 1));
      if (i > 0) best = std::min(best, D(i - 1, j));
      if (j > 0) best = std::min(best, D(i, j - 1));
      D(i, j) = best + c(i, j);
    }
  DtwPath out;
  out.cost = D(n - 1, m - 1);
  Eigen::Index i = n - 1, j = m - 1;
  out.path.push_back({static_cast<int>(i), static_cast<int>(j)});
  while (i > 0 || j > 0) {
    // The predecessor D(i, j) − c(i, j) came from; ties go to the diagonal.
    if (i > 0 && j > 0 && D(i - 1, j - 1) <= std::min(D(i - 1, j), D(i, j - 1))) --i, --j;
    else if (j == 0 || (i > 0 && D(i - 1, j) <= D(i, j - 1))) --i;
    else --j;
    out.path.push_back({static_cast<int>(i), static_cast<int>(j)});
  }
  std::reverse(out.path.begin(), out.path.end());
  return out;
}

Eigen::MatrixXd retime_cost_matrix(const Sequence& source_lip, const Sequence& target_lip,
                                   const std::vector<double>& source_times, const std::vector<double>& target_times) {
  check_sequence(source_lip, "source");
  check_sequence(target_lip, "target");
  if ((!source_times.empty() && source_times.size() != source_lip.size()) ||
      (!target_times.empty() && target_times.size() != target_lip.size()))
    throw Error("retime", "frame times do not match the frames");
  const Sequence ms = velocities(source_lip, source_times), mt = velocities(target_lip, target_times);
  Eigen::MatrixXd cost(static_cast<Eigen::Index>(ms.size()), static_cast<Eigen::Index>(mt.size()));
  Eigen::VectorXf row_min, col_min;
  for (size_t a = 0; a < ms.size(); ++a)
    for (size_t b = 0; b < mt.size(); ++b)
      cost(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b)) = pair_cost(ms[a], mt[b], row_min, col_min);
  return cost;
}

RetimeMap retime(const Sequence& source_lip, const Sequence& target_lip, const RetimeOptions& o) {
  check_sequence(source_lip, "source");
  check_sequence(target_lip, "target");
  if (!(o.source_fps > 0) || !(o.target_fps > 0)) throw Error("retime", "frame rates must be positive");
  if (!(o.lowpass_sigma_s >= 0)) throw Error("retime", "low-pass sigma must not be negative");
  const auto ns = static_cast<int>(source_lip.size()), nt = static_cast<int>(target_lip.size());
  RetimeMap out;
  out.direction = o.direction;
  out.source_fps = o.source_fps;
  out.target_fps = o.target_fps;
  out.source_times_s = frame_times(source_lip.size(), o.source_times_s, o.source_fps);
  out.target_times_s = frame_times(target_lip.size(), o.target_times_s, o.target_fps);
  const std::vector<double>&st = out.source_times_s, &tt = out.target_times_s;
  if (o.direction == RetimeDirection::Off) {  // the source frame at the target frame's time
    for (int k = 0; k < nt; ++k) {
      out.smooth.push_back(index_at(st, tt[static_cast<size_t>(k)]));
      out.map.push_back(static_cast<int>(std::lround(out.smooth.back())));
    }
    return out;
  }

  // DTW on a common time base (the finer average frame rate) so equal indices
  // are equal times, whatever each clip's own (variable) timing.
  const double rate = std::max(average_rate(st, o.source_fps), average_rate(tt, o.target_fps));
  const Sequence s = resample(source_lip, st, rate), t = resample(target_lip, tt, rate);
  std::vector<double> base_s(s.size()), base_t(t.size());
  for (size_t k = 0; k < base_s.size(); ++k) base_s[k] = static_cast<double>(k) / rate;
  for (size_t k = 0; k < base_t.size(); ++k) base_t[k] = static_cast<double>(k) / rate;
  const DtwPath d = dtw(retime_cost_matrix(s, t, base_s, base_t));  // Eq. 6 velocities per second
  out.cost = d.cost;
  const auto frame_of = [](const std::vector<double>& times, double x) {
    return static_cast<int>(std::lround(index_at(times, x)));
  };
  for (const auto& [i, j] : d.path) {
    const std::pair<int, int> p{frame_of(st, i / rate), frame_of(tt, j / rate)};
    if (out.path.empty() || out.path.back() != p) out.path.push_back(p);
  }

  // One value per sample of the driving sequence: the mean matched index of the other.
  const bool to_target = o.direction == RetimeDirection::SourceToTarget;
  const size_t drive_n = to_target ? t.size() : s.size();
  std::vector<double> sum(drive_n, 0), count(drive_n, 0);
  for (const auto& [i, j] : d.path) {
    const auto k = static_cast<size_t>(to_target ? j : i);
    sum[k] += to_target ? i : j;
    count[k] += 1;
  }
  for (size_t k = 0; k < drive_n; ++k) sum[k] /= count[k];  // every index is on a monotonic path
  const std::vector<double> smooth = lowpass(sum, o.lowpass_sigma_s * rate);

  // Back to the driving sequence's own frames (at their times) and the other
  // one's frame numbers (the frame at the matched time).
  const std::vector<double>& drive_t = to_target ? tt : st;
  const std::vector<double>& other_t = to_target ? st : tt;
  const int drive_frames = to_target ? nt : ns, other_frames = to_target ? ns : nt;
  for (int k = 0; k < drive_frames; ++k) {
    const double v = index_at(other_t, interpolate(smooth, drive_t[static_cast<size_t>(k)] * rate) / rate);
    out.smooth.push_back(std::clamp(v, 0.0, static_cast<double>(other_frames - 1)));
    out.map.push_back(static_cast<int>(std::lround(out.smooth.back())));
  }
  return out;
}

Eigen::Matrix3Xf lip_loop(const std::vector<int32_t>& loop, const Eigen::VectorXf& face) {
  Eigen::Matrix3Xf out(3, static_cast<Eigen::Index>(loop.size()));
  for (size_t i = 0; i < loop.size(); ++i) {
    if (loop[i] < 0 || 3 * static_cast<Eigen::Index>(loop[i]) + 2 >= face.size())
      throw Error("retime", "lip-loop vertex " + std::to_string(loop[i]) + " is not in the face");
    out.col(static_cast<Eigen::Index>(i)) = face.segment<3>(3 * loop[i]);
  }
  return out;
}

// ---------------------------------------------------------------------------
// Online retime (retime.h): retime()'s DTW row by row as the source arrives.

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

OnlineRetime::OnlineRetime(std::vector<Eigen::Matrix3Xf> target_lip, const RetimeOptions& o, double source_fps,
                           int horizon)
    : options_(o), horizon_(horizon) {
  check_sequence(target_lip, "target");
  if (!(o.target_fps > 0) || !(source_fps > 0)) throw Error("retime", "frame rates must be positive");
  if (!(o.lowpass_sigma_s >= 0)) throw Error("retime", "low-pass sigma must not be negative");
  if (horizon < 1) throw Error("retime", "online horizon must be at least one sample");
  if (o.direction == RetimeDirection::TargetToSource)
    throw Error("retime", "the online retime follows the target's frames (source->target or off), not the source's");
  options_.source_fps = source_fps;
  target_times_ = frame_times(target_lip.size(), o.target_times_s, o.target_fps);
  map_.direction = o.direction;
  map_.source_fps = source_fps;
  map_.target_fps = o.target_fps;
  map_.target_times_s = target_times_;
  map_.map.assign(target_times_.size(), 0);
  map_.smooth.assign(target_times_.size(), 0);
  if (o.direction == RetimeDirection::Off) return;
  rate_ = std::max(average_rate(target_times_, o.target_fps), source_fps);
  const Sequence t = resample(target_lip, target_times_, rate_);
  std::vector<double> base_t(t.size());
  for (size_t k = 0; k < base_t.size(); ++k) base_t[k] = static_cast<double>(k) / rate_;
  target_velocity_ = velocities(t, base_t);
  column_sum_.assign(t.size(), 0);
  column_count_.assign(t.size(), 0);
  smooth_.assign(t.size(), 0);
}

int OnlineRetime::lag_samples() const {
  const long last = first_row_ + static_cast<long>(D_.size()) - 1;
  return committed_.empty() ? static_cast<int>(last + 1) : static_cast<int>(last - committed_.back().first);
}

void OnlineRetime::push(const Eigen::Matrix3Xf& lip, double time_s) {
  if (finished_) throw Error("retime", "a source frame pushed after the online retime finished");
  if (lip.cols() == 0 || (!source_lip_.empty() && lip.cols() != source_lip_.front().cols()))
    throw Error("retime", "source lip loop changes size or is empty");
  if (!std::isfinite(time_s)) throw Error("retime", "source frame time is not finite");
  if (source_lip_.empty()) map_.source_times_s.push_back(time_s);  // the origin, replaced below
  const double t = time_s - map_.source_times_s.front();
  if (!source_times_.empty() && !(t > source_times_.back()))
    throw Error("retime", "source frame times must increase (frame " + std::to_string(source_times_.size()) + ")");
  source_lip_.push_back(lip);
  source_times_.push_back(t);
  if (options_.direction == RetimeDirection::SourceToTarget) add_base_samples(false);
  advance_ready();
}

void OnlineRetime::finish() {
  if (finished_) return;
  if (source_lip_.empty()) throw Error("retime", "source has no frames");
  finished_ = true;
  map_.source_times_s = source_times_;
  if (options_.direction == RetimeDirection::SourceToTarget) {
    add_base_samples(true);
    // The path's end: (n − 1, m − 1), back to the last committed cell.
    const long n = first_row_ + static_cast<long>(D_.size()), m = static_cast<long>(target_velocity_.size());
    commit(m - 1, n - 1);
    map_.cost = D_.back()[static_cast<size_t>(m - 1)];
    final_columns_ = column_sum_.size();
    const auto frame_of = [](const std::vector<double>& times, double x) {
      return static_cast<int>(std::lround(index_at(times, x)));
    };
    for (const auto& [i, j] : committed_) {
      const std::pair<int, int> p{frame_of(source_times_, i / rate_), frame_of(target_times_, j / rate_)};
      if (map_.path.empty() || map_.path.back() != p) map_.path.push_back(p);
    }
  }
  advance_ready();
}

// The source resampled at k / rate (retime()'s resample), a sample once the
// frames around its time are pushed (all of them at the end); then the
// velocities (retime()'s centred differences) and a DP row for each.
void OnlineRetime::add_base_samples(bool final) {
  const std::vector<double>& st = source_times_;
  const auto last = final ? static_cast<size_t>(std::floor(st.back() * rate_ + 1e-9)) : 0;
  for (;;) {
    const size_t k = source_base_.size();
    const double x_t = static_cast<double>(k) / rate_;
    if (final ? k > last : !(x_t < st.back())) break;
    const double x = index_at(st, x_t);
    const auto i = static_cast<size_t>(std::floor(x));
    const auto f = static_cast<float>(x - static_cast<double>(i));
    source_base_.push_back(i + 1 < source_lip_.size() ? ((1 - f) * source_lip_[i] + f * source_lip_[i + 1]).eval()
                                                      : source_lip_[i]);
  }
  const Sequence& s = source_base_;
  const size_t n = s.size();
  const auto at = [&](size_t i) { return static_cast<double>(i) / rate_; };
  const auto diff = [&](size_t a, size_t b) {
    return ((s[b] - s[a]) / static_cast<float>(std::max(at(b) - at(a), 1e-9))).eval();
  };
  while (source_velocities_ < n) {
    const size_t k = source_velocities_;
    if (k + 1 < n) add_row(k == 0 ? diff(0, 1) : diff(k - 1, k + 1));
    else if (!final) break;
    else add_row(n < 2 ? Eigen::Matrix3Xf::Zero(3, s.front().cols()).eval() : diff(n - 2, n - 1));
    ++source_velocities_;
  }
}

// One DP row (dtw()'s recurrence and order), then the path committed up to
// `horizon` rows behind it.
void OnlineRetime::add_row(const Eigen::Matrix3Xf& v) {
  const size_t m = target_velocity_.size();
  std::vector<double> c(m);
  Eigen::VectorXf row_min, col_min;
  for (size_t j = 0; j < m; ++j) c[j] = pair_cost(v, target_velocity_[j], row_min, col_min);
  cost_.push_back(std::move(c));
  D_.emplace_back(m);
  recompute_from(first_row_ + static_cast<long>(D_.size()) - 1);
  const long i = first_row_ + static_cast<long>(D_.size()) - 1;
  if (finished_) return;  // finish() ends the path itself
  const long keep = i - horizon_;
  if (keep < 0 || (!committed_.empty() && keep <= committed_.back().first)) return;
  // The frontier's cheapest cell per path cell, then the path back from it kept to row `keep`.
  const std::vector<double>& Di = D_.back();
  size_t best = 0;
  for (size_t j = 1; j < m; ++j)
    if (Di[j] / static_cast<double>(i + static_cast<long>(j) + 2) <
        Di[best] / static_cast<double>(i + static_cast<long>(best) + 2))
      best = j;
  commit(static_cast<long>(best), keep);
}

// The rows from `row` on, again from the one before it (the first kept row:
// only its committed cell and the steps along it).
void OnlineRetime::recompute_from(long row) {
  const long last = first_row_ + static_cast<long>(D_.size()) - 1;
  const size_t m = target_velocity_.size();
  for (long i = row; i <= last; ++i) {
    std::vector<double>& d = D_[static_cast<size_t>(i - first_row_)];
    const std::vector<double>& c = cost_[static_cast<size_t>(i - first_row_)];
    if (i == first_row_ && !committed_.empty()) {
      const auto c0 = static_cast<size_t>(committed_.back().second);
      for (size_t j = 0; j < c0; ++j) d[j] = kInf;
      for (size_t j = c0 + 1; j < m; ++j) d[j] = d[j - 1] + c[j];
      continue;
    }
    const std::vector<double>* up = i > first_row_ ? &D_[static_cast<size_t>(i - 1 - first_row_)] : nullptr;
    for (size_t j = 0; j < m; ++j) {
      double best = i == 0 && j == 0 ? 0 : kInf;
      if (up && j > 0) best = std::min(best, (*up)[j - 1]);
      if (up) best = std::min(best, (*up)[j]);
      if (j > 0) best = std::min(best, d[j - 1]);
      d[j] = best + c[j];
    }
  }
}

// The path back from (last row, `column`) to the last committed cell (or
// (0, 0)) with dtw()'s ties; its cells up to row `keep` are committed, the
// rows before `keep` dropped and the rest redone through the new end.
void OnlineRetime::commit(long column, long keep) {
  const long last = first_row_ + static_cast<long>(D_.size()) - 1;
  const auto Dat = [&](long i, long j) { return D_[static_cast<size_t>(i - first_row_)][static_cast<size_t>(j)]; };
  const bool anchored = !committed_.empty();
  const long r0 = anchored ? committed_.back().first : 0, c0 = anchored ? committed_.back().second : 0;
  std::vector<std::pair<int, int>> back;
  long i = last, j = column;
  back.push_back({static_cast<int>(i), static_cast<int>(j)});
  while (i > r0 || j > c0) {
    if (i == r0) --j;  // along the committed row to its cell
    else if (i > 0 && j > 0 && Dat(i - 1, j - 1) <= std::min(Dat(i - 1, j), Dat(i, j - 1))) --i, --j;
    else if (j == 0 || (i > 0 && Dat(i - 1, j) <= Dat(i, j - 1))) --i;
    else --j;
    back.push_back({static_cast<int>(i), static_cast<int>(j)});
  }
  if (anchored) back.pop_back();  // the committed cell itself
  std::reverse(back.begin(), back.end());
  for (const auto& cell : back) {
    if (cell.first > keep) break;
    committed_.push_back(cell);
    column_sum_[static_cast<size_t>(cell.second)] += cell.first;
    column_count_[static_cast<size_t>(cell.second)] += 1;
  }
  if (committed_.empty()) return;
  final_columns_ = static_cast<size_t>(committed_.back().second);
  if (finished_ && keep >= last) return;
  const long drop = committed_.back().first - first_row_;
  D_.erase(D_.begin(), D_.begin() + drop);
  cost_.erase(cost_.begin(), cost_.begin() + drop);
  first_row_ += drop;
  recompute_from(first_row_);
}

// The low-pass and the map as far as their inputs are final.
void OnlineRetime::advance_ready() {
  const std::vector<double>& st = source_times_;
  const size_t nt = target_times_.size();
  if (options_.direction == RetimeDirection::Off) {
    while (ready_ < nt && (finished_ || target_times_[ready_] < st.back())) {
      map_.smooth[ready_] = index_at(st, target_times_[ready_]);
      map_.map[ready_] = static_cast<int>(std::lround(map_.smooth[ready_]));
      ++ready_;
    }
    return;
  }
  const size_t m = column_sum_.size();
  const Lowpass lp(m, options_.lowpass_sigma_s * rate_);
  std::vector<double> f(m, 0);  // the mean matched source sample per final column (its sum is kept)
  const size_t known = finished_ ? m : final_columns_;
  for (size_t j = 0; j < known; ++j) f[j] = column_sum_[j] / column_count_[j];
  const auto reach = static_cast<size_t>(lp.r);
  while (smooth_final_ < m && (finished_ || smooth_final_ + reach < known)) {
    smooth_[smooth_final_] = lp.at(f, static_cast<long>(smooth_final_));
    ++smooth_final_;
  }
  const double n_source = static_cast<double>(st.size() - 1);
  while (ready_ < nt) {
    const double x = std::clamp(target_times_[ready_] * rate_, 0.0, static_cast<double>(m - 1));
    const auto i = static_cast<size_t>(std::floor(x));
    if (!finished_ && std::min(i + 1, m - 1) >= smooth_final_) break;
    const double y = interpolate(smooth_, target_times_[ready_] * rate_) / rate_;
    if (!finished_ && !(y < st.back())) break;
    map_.smooth[ready_] = std::clamp(index_at(st, y), 0.0, n_source);
    map_.map[ready_] = static_cast<int>(std::lround(map_.smooth[ready_]));
    ++ready_;
  }
}

}  // namespace facebooth
