// Mean-value coordinates (Floater 2003), in the form of Hormann & Floater 2006:
// signed angles, so the coordinates are defined (and reproduce linear
// functions) inside any polygon, star-shaped or not, and for nested loops.
#include <cmath>
#include <string>

#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"

namespace facebooth {
namespace {

constexpr double kOnBoundary = 1e-12;  // relative: |sin α| below this on an edge, r below this · size on a vertex

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

double signed_area2(const std::vector<Eigen::Vector2d>& p) {
  double a = 0;
  for (size_t i = 0; i < p.size(); ++i) a += cross(p[i], p[(i + 1) % p.size()]);
  return a;
}

}  // namespace

Eigen::VectorXd mean_value_coordinates(const Eigen::Vector2d& x,
                                       const std::vector<std::vector<Eigen::Vector2d>>& loops) {
  if (loops.empty()) throw Error("mvc", "no polygon loops");
  Eigen::Index total = 0;
  double size = 0;
  std::vector<double> orientation(loops.size());
  for (size_t l = 0; l < loops.size(); ++l) {
    const auto& loop = loops[l];
    if (loop.size() < 3)
      throw Error("mvc", "loop " + std::to_string(l) + " has " + std::to_string(loop.size()) + " vertices (need 3)");
    const double a = signed_area2(loop);
    if (a == 0) throw Error("mvc", "loop " + std::to_string(l) + " has zero area");
    // Region on the left of every loop: outer counter-clockwise, holes clockwise.
    // Reversing a loop negates its weights, so a factor of ±1 does it.
    orientation[l] = (a > 0 ? 1.0 : -1.0) * (l == 0 ? 1.0 : -1.0);
    for (const auto& p : loop) size = std::max(size, (p - x).cwiseAbs().maxCoeff());
    total += static_cast<Eigen::Index>(loop.size());
  }

  Eigen::VectorXd w = Eigen::VectorXd::Zero(total);
  std::vector<Eigen::Vector2d> s;
  std::vector<double> r, tan_half;
  Eigen::Index base = 0;
  for (size_t l = 0; l < loops.size(); ++l) {
    const auto& loop = loops[l];
    const size_t m = loop.size();
    s.resize(m);
    r.resize(m);
    tan_half.resize(m);
    for (size_t i = 0; i < m; ++i) {
      s[i] = loop[i] - x;
      r[i] = s[i].norm();
      if (r[i] <= kOnBoundary * size) {  // on a vertex: its value, exactly
        w.setZero();
        w(base + static_cast<Eigen::Index>(i)) = 1;
        return w;
      }
    }
    for (size_t i = 0; i < m; ++i) {
      const size_t j = (i + 1) % m;
      const double a = cross(s[i], s[j]);  // r_i r_j sin α_i
      const double d = s[i].dot(s[j]);     // r_i r_j cos α_i
      const double rr = r[i] * r[j];
      if (std::abs(a) <= kOnBoundary * rr && d < 0) {  // on edge i–j: linear interpolation
        w.setZero();
        w(base + static_cast<Eigen::Index>(i)) = r[j] / (r[i] + r[j]);
        w(base + static_cast<Eigen::Index>(j)) = r[i] / (r[i] + r[j]);
        return w;
      }
      // tan(α/2) = sin α / (1 + cos α) = (1 − cos α) / sin α: the form without
      // cancellation for the sign of cos α.
      tan_half[i] = d >= 0 ? a / (rr + d) : (rr - d) / a;
    }
    for (size_t i = 0; i < m; ++i)
      w(base + static_cast<Eigen::Index>(i)) = orientation[l] * (tan_half[(i + m - 1) % m] + tan_half[i]) / r[i];
    base += static_cast<Eigen::Index>(m);
  }
  const double sum = w.sum();
  if (sum == 0 || !std::isfinite(sum)) throw Error("mvc", "weights do not normalise (point far outside the polygon?)");
  return w / sum;
}

Eigen::VectorXd mean_value_coordinates(const Eigen::Vector2d& x, const std::vector<Eigen::Vector2d>& polygon) {
  return mean_value_coordinates(x, std::vector<std::vector<Eigen::Vector2d>>{polygon});
}

}  // namespace facebooth
