// N-mode SVD of the data tensor and Eqs. 1–4 (Dale et al. 2011, §4).
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "pipeline/common/error.h"
#include "pipeline/model/model.h"

namespace facebooth {

const char* attribute_name(Attribute a) {
  switch (a) {
    case Attribute::Identity: return "identity";
    case Attribute::Expression: return "expression";
    case Attribute::Viseme: return "viseme";
  }
  return "?";
}

const Eigen::VectorXf& Weights::of(Attribute a) const {
  return a == Attribute::Identity ? id : a == Attribute::Expression ? expr : vis;
}
Eigen::VectorXf& Weights::of(Attribute a) {
  return a == Attribute::Identity ? id : a == Attribute::Expression ? expr : vis;
}

namespace {

// Leading eigenvectors of a symmetric Gram matrix, largest first, each with its
// largest-magnitude entry positive (a fixed sign makes builds reproducible).
Eigen::MatrixXd leading_vectors(const Eigen::MatrixXd& gram, int rank) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(gram);
  const int n = static_cast<int>(gram.rows());
  Eigen::MatrixXd u(n, rank);
  for (int k = 0; k < rank; ++k) {
    Eigen::VectorXd v = es.eigenvectors().col(n - 1 - k);  // ascending order
    Eigen::Index imax = 0;
    v.cwiseAbs().maxCoeff(&imax);
    if (v(imax) < 0) v = -v;
    u.col(k) = v;
  }
  return u;
}

// kron(a, b) with b varying fastest.
Eigen::VectorXf kron(const Eigen::VectorXf& a, const Eigen::VectorXf& b) {
  Eigen::VectorXf out(a.size() * b.size());
  for (Eigen::Index i = 0; i < a.size(); ++i) out.segment(i * b.size(), b.size()) = a(i) * b;
  return out;
}

}  // namespace

FaceModel FaceModel::build(const ScanSet& s, ModelRanks ranks) {
  const int dims[3] = {s.n_id, s.n_expr, s.n_vis};
  const int n = s.n_id * s.n_expr * s.n_vis;
  if (n == 0 || s.data.cols() != n || s.data.rows() != 3 * s.vertex_count)
    throw Error(s.source, "scan set is inconsistent (data is " + std::to_string(s.data.rows()) + " x " +
                              std::to_string(s.data.cols()) + ")");
  int r[3] = {ranks.id, ranks.expr, ranks.vis};
  for (int m = 0; m < 3; ++m) {
    if (r[m] <= 0 || r[m] > dims[m]) r[m] = dims[m];
  }

  // Gram matrix of all scans; the mode-m Gram matrices are its partial traces.
  const Eigen::MatrixXd x = s.data.cast<double>();
  const Eigen::MatrixXd k = x.transpose() * x;
  std::array<Eigen::MatrixXd, 3> grams;
  for (int m = 0; m < 3; ++m) grams[m] = Eigen::MatrixXd::Zero(dims[m], dims[m]);
  for (int a = 0; a < n; ++a) {
    const int ia = a / (s.n_expr * s.n_vis), ea = (a / s.n_vis) % s.n_expr, va = a % s.n_vis;
    for (int b = 0; b < n; ++b) {
      const int ib = b / (s.n_expr * s.n_vis), eb = (b / s.n_vis) % s.n_expr, vb = b % s.n_vis;
      if (ea == eb && va == vb) grams[0](ia, ib) += k(a, b);
      if (ia == ib && va == vb) grams[1](ea, eb) += k(a, b);
      if (ia == ib && ea == eb) grams[2](va, vb) += k(a, b);
    }
  }

  FaceModel model;
  model.vertex_count_ = s.vertex_count;
  model.topology_ = s.topology;
  model.source_ = s.source;
  model.units_ = s.units;
  model.names_ = {s.identity_names, s.expression_names, s.viseme_names};
  std::array<Eigen::MatrixXd, 3> u;
  for (int m = 0; m < 3; ++m) {
    // Modes whose singular value is negligible carry no shape, only ill-conditioning
    // (e.g. 16 identities spanning an 11-dimensional space): drop them.
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(grams[m], Eigen::EigenvaluesOnly);
    const Eigen::VectorXd ev = es.eigenvalues();  // ascending; singular values squared
    int numerical = 0;
    for (Eigen::Index k = 0; k < ev.size(); ++k) numerical += ev(k) > 1e-10 * ev(ev.size() - 1);
    r[m] = std::min(r[m], std::max(numerical, 1));
    u[m] = leading_vectors(grams[m], r[m]);
    model.modes_[m] = u[m].cast<float>();
    model.means_[m] = u[m].colwise().mean().transpose().cast<float>();
  }

  // M = D ×2 U_idᵀ ×3 U_exprᵀ ×4 U_visᵀ = D · (U_id ⊗ U_expr ⊗ U_vis).
  const int R = r[0] * r[1] * r[2];
  Eigen::MatrixXd kr(n, R);
  for (int a = 0; a < n; ++a) {
    const int i = a / (s.n_expr * s.n_vis), e = (a / s.n_vis) % s.n_expr, v = a % s.n_vis;
    for (int p = 0; p < r[0]; ++p)
      for (int q = 0; q < r[1]; ++q)
        for (int w = 0; w < r[2]; ++w) kr(a, (p * r[1] + q) * r[2] + w) = u[0](i, p) * u[1](e, q) * u[2](v, w);
  }
  model.core_[0] = (x * kr).transpose().cast<float>();  // R × 3K
  model.finalize();
  model.hash_ = model.compute_hash();
  return model;
}

void FaceModel::finalize() {
  const int r0 = rank(Attribute::Identity), r1 = rank(Attribute::Expression), r2 = rank(Attribute::Viseme);
  const int R = r0 * r1 * r2;
  const Eigen::MatrixXf& m = core_[0];
  // core_[1]: expression slowest, then id, then vis; core_[2]: vis, id, expr.
  core_[1].resize(R, m.cols());
  core_[2].resize(R, m.cols());
  for (int p = 0; p < r0; ++p)
    for (int q = 0; q < r1; ++q)
      for (int w = 0; w < r2; ++w) {
        const int src = (p * r1 + q) * r2 + w;
        core_[1].row((q * r0 + p) * r2 + w) = m.row(src);
        core_[2].row((w * r0 + p) * r1 + q) = m.row(src);
      }
  hash_.clear();
}

Weights FaceModel::scan_weights(int id, int expr, int vis) const {
  const int ids[3] = {id, expr, vis};
  Weights w;
  for (int m = 0; m < 3; ++m) {
    if (ids[m] < 0 || ids[m] >= modes_[m].rows())
      throw Error(std::string(attribute_name(static_cast<Attribute>(m))),
                  "scan " + std::to_string(ids[m]) + " out of range 0.." + std::to_string(modes_[m].rows() - 1));
    w.of(static_cast<Attribute>(m)) = modes_[m].row(ids[m]).transpose();
  }
  return w;
}

Weights FaceModel::named_weights(const std::string& id, const std::string& expr, const std::string& vis) const {
  const std::string want[3] = {id, expr, vis};
  Weights w = mean();
  for (int m = 0; m < 3; ++m) {
    const std::string& name = want[m];
    if (name.empty() || name == "mean") continue;
    const auto& names = names_[m];
    auto it = std::find(names.begin(), names.end(), name);
    int row = -1;
    if (it != names.end()) {
      row = static_cast<int>(it - names.begin());
    } else if (!name.empty() && std::all_of(name.begin(), name.end(), ::isdigit)) {
      row = std::stoi(name);
    }
    if (row < 0 || row >= modes_[m].rows()) {
      std::string known;
      for (const auto& nm : names) known += (known.empty() ? "" : ", ") + nm;
      throw Error(std::string(attribute_name(static_cast<Attribute>(m))) + " '" + name + "'",
                  "unknown; use mean, a number 0.." + std::to_string(modes_[m].rows() - 1) + " or one of: " + known);
    }
    w.of(static_cast<Attribute>(m)) = modes_[m].row(row).transpose();
  }
  return w;
}

Eigen::VectorXf FaceModel::face(const Weights& w) const {
  return core_[0].transpose() * kron(w.id, kron(w.expr, w.vis));
}

Eigen::VectorXf FaceModel::face(const Weights& w, const std::vector<int32_t>& vertices) const {
  const Eigen::VectorXf k = kron(w.id, kron(w.expr, w.vis));
  Eigen::VectorXf out(3 * vertices.size());
  for (size_t i = 0; i < vertices.size(); ++i)
    for (int c = 0; c < 3; ++c) out(3 * i + c) = core_[0].col(3 * vertices[i] + c).dot(k);
  return out;
}

Eigen::MatrixXf FaceModel::attribute_matrix(Attribute a, const Weights& w,
                                            const std::vector<int32_t>& vertices) const {
  const int m = idx(a);
  // The two fixed attributes, in the order core_[m] lays them out.
  Eigen::VectorXf other;
  switch (a) {
    case Attribute::Identity: other = kron(w.expr, w.vis); break;
    case Attribute::Expression: other = kron(w.id, w.vis); break;
    case Attribute::Viseme: other = kron(w.id, w.expr); break;
  }
  const int ra = rank(a);
  const int rows = vertices.empty() ? 3 * vertex_count_ : 3 * static_cast<int>(vertices.size());
  Eigen::MatrixXf out(rows, ra);
  const Eigen::MatrixXf& core = core_[m];
  for (int j = 0; j < rows; ++j) {
    const int col = vertices.empty() ? j : 3 * vertices[j / 3] + j % 3;
    // Coefficients of coordinate `col`: (other.size()) × ra, attribute slowest.
    const Eigen::Map<const Eigen::MatrixXf> c(core.col(col).data(), other.size(), ra);
    out.row(j) = other.transpose() * c;
  }
  return out;
}

namespace {
// argmin ‖Bw − y‖² + μ‖w − w̄‖² subject to w̄ᵀw = w̄ᵀw̄, from AᵀA and Aᵀy.
// The constraint fixes the multilinear gauge: Eq. 1 is homogeneous in each
// attribute (weights ×k = face ×k), so without it the size of a face and the
// pose scale s trade freely. w̄ = U_iᵀ1/D, so the constraint says the weights
// are an affine combination of the attribute's scans (exact with full rank).
Eigen::VectorXf ridge_solve(const Eigen::MatrixXf& ata, const Eigen::VectorXf& atg, const Eigen::VectorXf& mean,
                            float ridge, const Eigen::VectorXf* prior = nullptr, float prior_weight = 0) {
  const Eigen::Index r = ata.rows();
  const double scale = std::max(ata.trace(), 1e-12f) / static_cast<double>(r);
  const double mu = static_cast<double>(ridge) * scale;
  const double tau = prior ? static_cast<double>(prior_weight) * scale : 0.0;
  Eigen::MatrixXd lhs = ata.cast<double>();
  lhs.diagonal().array() += mu + tau;
  const Eigen::VectorXd m = mean.cast<double>();
  Eigen::VectorXd rhs = atg.cast<double>() + mu * m;
  if (prior) rhs += tau * prior->cast<double>();
  const auto ldlt = lhs.ldlt();
  const Eigen::VectorXd w0 = ldlt.solve(rhs), h = ldlt.solve(m);
  const double denom = m.dot(h);
  if (!(std::abs(denom) > 1e-300)) return w0.cast<float>();
  const double lambda = (m.dot(w0) - m.squaredNorm()) / denom;
  return (w0 - lambda * h).cast<float>();
}
}  // namespace

Eigen::VectorXf FaceModel::fit_attribute(Attribute a, const Weights& w, const Eigen::VectorXf& g, float ridge,
                                         const std::vector<int32_t>& vertices) const {
  const Eigen::MatrixXf A = attribute_matrix(a, w, vertices);
  if (g.size() != A.rows())
    throw Error("fit_attribute", "target has " + std::to_string(g.size()) + " values, expected " +
                                     std::to_string(A.rows()));
  return ridge_solve(A.transpose() * A, A.transpose() * g, mean_weights(a), ridge);
}

// Used by pose.cpp's 2D fit; declared there.
Eigen::VectorXf ridge_solve_for_fit(const Eigen::MatrixXf& ata, const Eigen::VectorXf& atg,
                                    const Eigen::VectorXf& mean, float ridge, const Eigen::VectorXf* prior,
                                    float prior_weight) {
  return ridge_solve(ata, atg, mean, ridge, prior, prior_weight);
}

}  // namespace facebooth
