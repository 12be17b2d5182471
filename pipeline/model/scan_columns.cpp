// Identity draws and scan columns shared by the ICT and default scan sets (scan_columns.h).
#include "pipeline/model/scan_columns.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "pipeline/common/error.h"

namespace facebooth {

std::vector<Eigen::VectorXf> sample_identity_offsets(const std::vector<Eigen::VectorXf>& basis, int count,
                                                     uint32_t seed, double limit) {
  const Eigen::Index length = basis.empty() ? 0 : basis.front().size();
  std::mt19937 rng(seed);
  std::vector<Eigen::VectorXf> out(static_cast<size_t>(std::max(count, 0)), Eigen::VectorXf::Zero(length));
  for (size_t i = 1; i < out.size(); ++i)
    for (const Eigen::VectorXf& b : basis) {
      const double u1 = (static_cast<double>(rng()) + 1.0) / 4294967297.0, u2 = static_cast<double>(rng()) / 4294967296.0;
      const double z = std::clamp(std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2), -limit, limit);
      out[i] += static_cast<float>(z) * b;
    }
  return out;
}

Eigen::MatrixXf scan_columns(const ScanSet& layout, const Eigen::VectorXf& base,
                             const std::vector<Eigen::VectorXf>& identity,
                             const std::vector<Eigen::VectorXf>& expression,
                             const std::vector<Eigen::VectorXf>& viseme) {
  const Eigen::Index length = 3 * static_cast<Eigen::Index>(layout.vertex_count);
  if (identity.size() != static_cast<size_t>(layout.n_id) || expression.size() != static_cast<size_t>(layout.n_expr) ||
      viseme.size() != static_cast<size_t>(layout.n_vis))
    throw Error("scan set", "offset counts do not match the identity, expression and viseme counts");
  auto check = [&](const std::vector<Eigen::VectorXf>& offsets) {
    for (const Eigen::VectorXf& o : offsets)
      if (o.size() != length) throw Error("scan set", "an offset is not 3 floats per vertex");
  };
  check({base});
  check(identity);
  check(expression);
  check(viseme);
  Eigen::MatrixXf data(length, layout.n_id * layout.n_expr * layout.n_vis);
  for (int i = 0; i < layout.n_id; ++i)
    for (int e = 0; e < layout.n_expr; ++e)
      for (int v = 0; v < layout.n_vis; ++v)
        data.col(layout.column(i, e, v)) = base + identity[static_cast<size_t>(i)] +
                                           expression[static_cast<size_t>(e)] + viseme[static_cast<size_t>(v)];
  return data;
}

}  // namespace facebooth
