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
std::vector<double> lowpass(const std::vector<double>& f, double sigma) {
  const auto n = static_cast<long>(f.size());
  if (sigma < 1e-6 || n < 2) return f;
  const long r = static_cast<long>(std::ceil(3 * sigma));
  std::vector<double> w(static_cast<size_t>(2 * r + 1));
  double wsum = 0;
  for (long k = -r; k <= r; ++k) wsum += w[static_cast<size_t>(k + r)] = std::exp(-0.5 * k * k / (sigma * sigma));
  auto at = [&](long i) {
    if (i < 0) return 2 * f[0] - f[static_cast<size_t>(std::min(-i, n - 1))];
    if (i >= n) return 2 * f[static_cast<size_t>(n - 1)] - f[static_cast<size_t>(std::max(2 * (n - 1) - i, 0L))];
    return f[static_cast<size_t>(i)];
  };
  std::vector<double> out(f.size());
  for (long i = 0; i < n; ++i) {
    double acc = 0;
    for (long k = -r; k <= r; ++k) acc += w[static_cast<size_t>(k + r)] * at(i + k);
    out[static_cast<size_t>(i)] = acc / wsum;
  }
  return out;
}

double interpolate(const std::vector<double>& f, double x) {
  x = std::clamp(x, 0.0, static_cast<double>(f.size() - 1));
  const auto i = static_cast<size_t>(std::floor(x));
  if (i + 1 >= f.size()) return f.back();
  const double a = x - static_cast<double>(i);
  return (1 - a) * f[i] + a * f[i + 1];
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
  const auto average = [](const std::vector<double>& t, double fps) {
    return t.size() >= 2 && t.back() > 0 ? static_cast<double>(t.size() - 1) / t.back() : fps;
  };
  const double rate = std::max(average(st, o.source_fps), average(tt, o.target_fps));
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

}  // namespace facebooth
