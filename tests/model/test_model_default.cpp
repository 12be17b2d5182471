// The multilinear model (Eq. 1–4) on the built-in default scan set.
#include <catch2/catch.hpp>
#include <map>
#include <random>

#include "model_test_util.h"

using namespace facebooth;
using namespace facebooth::test;

TEST_CASE("default scan set: 16 x 5 x 5 scans on the MediaPipe mesh with a closed mouth hole") {
  const ScanSet& s = default_scans();
  CHECK(s.n_id == 16);
  CHECK(s.n_expr == 5);
  CHECK(s.n_vis == 5);
  CHECK(s.vertex_count >= 468);
  CHECK(s.topology.hole_centres.size() == 1);  // the mouth, opened and fanned shut
  check_annotations(s, 0.03);
}

TEST_CASE("default scan set: the forehead reaches 0.75 eye spacings above the brows, as one manifold surface") {
  const ScanSet& s = default_scans();
  const auto& t = s.topology;
  auto at = [&](int32_t v) -> Eigen::Vector3f { return s.data.block<3, 1>(3 * v, 0); };
  const auto& lm = t.landmarks;
  const float spacing = (0.5f * (at(lm[42]) + at(lm[45])) - 0.5f * (at(lm[36]) + at(lm[39]))).norm();
  float brow = -1e30f, top = -1e30f;
  for (int l = 17; l <= 26; ++l) brow = std::max(brow, at(lm[l]).y());
  for (int32_t v = 0; v < s.vertex_count; ++v) top = std::max(top, at(v).y());
  INFO("top of the mesh " << (top - brow) / spacing << " eye spacings above the highest brow landmark");
  // The canonical mesh alone: 0.50 (a raised target brow lay in its top ring); with the two rows 0.85.
  CHECK((top - brow) / spacing > 0.75f);
  CHECK((top - brow) / spacing < 1.0f);  // forehead, not the scalp
  // Every undirected edge on one or two triangles, each directed edge once:
  // the added rows keep the mesh manifold and its winding consistent.
  std::map<std::pair<int32_t, int32_t>, int> directed;
  for (const auto& tri : t.triangles)
    for (int k = 0; k < 3; ++k) ++directed[{tri[k], tri[(k + 1) % 3]}];
  int twice = 0, unpaired = 0;
  for (const auto& [e, n] : directed) {
    twice += n > 1;
    unpaired += !directed.count({e.second, e.first});
  }
  CHECK(twice == 0);
  CHECK(unpaired == static_cast<int>(t.boundary_loop.size()));  // the outer loop only: the mouth is fanned shut
  // The forehead faces the viewer (+z) in the neutral scan: no folded triangle.
  int folded = 0;
  for (const auto& tri : t.triangles) {
    if (at(tri[0]).y() < brow || at(tri[1]).y() < brow || at(tri[2]).y() < brow) continue;
    if ((at(tri[1]) - at(tri[0])).cross(at(tri[2]) - at(tri[0])).z() <= 0) ++folded;
  }
  CHECK(folded == 0);
}

TEST_CASE("untruncated default model reproduces every scan to float precision (Eq. 1)") {
  check_reproduces_scans(default_scans(), default_model(), 1e-3);
}

TEST_CASE("truncation error falls as the identity rank grows") {
  const ScanSet& s = default_scans();
  double previous = 1e30;
  for (int r : {1, 2, 4, 8, 16}) {
    const FaceModel m = FaceModel::build(s, {r, 0, 0});
    double sq = 0;
    for (int i = 0; i < s.n_id; ++i)
      for (int e = 0; e < s.n_expr; ++e)
        for (int v = 0; v < s.n_vis; ++v)
          sq += (m.face(m.scan_weights(i, e, v)) - s.data.col(s.column(i, e, v))).squaredNorm();
    const double rms = std::sqrt(sq / static_cast<double>(s.data.size()));
    INFO("identity rank " << r << ": RMS error " << rms << " cm");
    CHECK(rms < previous);
    previous = rms;
  }
  CHECK(previous < 1e-4);
}

TEST_CASE("Eq. 2: the attribute matrix reproduces face(w) for each attribute") {
  const FaceModel& m = default_model();
  const Weights w = m.named_weights("3", "smile", "oo");
  const Eigen::VectorXf f = m.face(w);
  for (Attribute a : {Attribute::Identity, Attribute::Expression, Attribute::Viseme}) {
    const Eigen::VectorXf fa = m.attribute_matrix(a, w) * w.of(a);
    CHECK((fa - f).cwiseAbs().maxCoeff() < 1e-3f);
  }
  const std::vector<int32_t> sub = {0, 5, 17, 100};
  const Eigen::VectorXf fs = m.face(w, sub);
  for (size_t i = 0; i < sub.size(); ++i) CHECK((fs.segment<3>(3 * i) - f.segment<3>(3 * sub[i])).norm() < 1e-4f);
}

TEST_CASE("Eq. 4 recovers known weights exactly without noise and within a bound with noise") {
  const FaceModel& m = default_model();
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  for (Attribute a : {Attribute::Identity, Attribute::Expression, Attribute::Viseme}) {
    Weights w = m.named_weights("5", "frown", "ee");
    // A random convex mix of the attribute's scans: a plausible unseen face.
    Eigen::VectorXf mix = Eigen::VectorXf::Zero(m.scans(a));
    for (int k = 0; k < mix.size(); ++k) mix(k) = u(rng);
    mix /= mix.sum();
    const Eigen::VectorXf truth = m.mode_matrix(a).transpose() * mix;
    w.of(a) = truth;
    const Eigen::VectorXf g = m.face(w);
    const Eigen::VectorXf fit = m.fit_attribute(a, w, g, 1e-9f);
    INFO(attribute_name(a) << ": noise-free weight error " << (fit - truth).norm() << " of " << truth.norm());
    CHECK((fit - truth).norm() < 1e-3f * truth.norm());

    // σ = 0.05 cm Gaussian noise on every coordinate: the fitted face stays within σ RMS of
    // the truth, and the weight error within 3× its least-squares expectation σ·sqrt(tr((AᵀA)⁻¹)).
    const float sigma = 0.05f;
    std::normal_distribution<float> noise(0, sigma);
    const Eigen::MatrixXd A = m.attribute_matrix(a, w).cast<double>();
    const double expected = sigma * std::sqrt((A.transpose() * A).inverse().trace());
    Eigen::VectorXf gn = g;
    for (Eigen::Index i = 0; i < gn.size(); ++i) gn(i) += noise(rng);
    Weights wn = w;
    wn.of(a) = m.fit_attribute(a, w, gn);
    const double rms = std::sqrt((m.face(wn) - g).squaredNorm() / static_cast<double>(g.size()));
    INFO(attribute_name(a) << ": with noise, weight error " << (wn.of(a) - truth).norm() << " (expected "
                           << expected << "), face RMS " << rms << " cm");
    CHECK(rms < sigma);
    CHECK((wn.of(a) - truth).norm() < 3 * expected);
  }
}

TEST_CASE("2D marker fit recovers a known pose and weights from synthetic projections") {
  check_marker_fit(default_model());
}

TEST_CASE("fit_pose recovers an exact pose and reports sensible Euler angles") {
  const FaceModel& m = default_model();
  const std::vector<int32_t> verts(m.topology().landmarks.begin(), m.topology().landmarks.end());
  const Eigen::VectorXf f = m.face(m.mean(), verts);
  const Eigen::Matrix3Xd X = Eigen::Map<const Eigen::Matrix3Xf>(f.data(), 3, 68).cast<double>();
  Pose truth = Pose::frontal(4.0, {100, 50});
  CHECK(truth.euler_deg().norm() < 1e-9);
  truth.R = truth.R * Eigen::AngleAxisd(30 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  CHECK(truth.euler_deg().x() == Approx(30).margin(1e-9));
  Eigen::Matrix2Xd p(2, 68);
  for (int k = 0; k < 68; ++k) p.col(k) = truth.project(X.col(k));
  const Pose fit = fit_pose(X, p);
  CHECK(Eigen::AngleAxisd(fit.R.transpose() * truth.R).angle() < 1e-6);
  CHECK(fit.s == Approx(4.0).epsilon(1e-6));
  CHECK((fit.t - truth.t).norm() < 1e-6);
}

TEST_CASE("named weights accept names, numbers and mean, and reject the unknown") {
  const FaceModel& m = default_model();
  CHECK(m.named_weights("mean", "smile", "aa").expr.isApprox(m.mode_matrix(Attribute::Expression).row(1).transpose()));
  CHECK(m.named_weights("2", "0", "rest").id.isApprox(m.mode_matrix(Attribute::Identity).row(2).transpose()));
  CHECK_THROWS_WITH(m.named_weights("mean", "grin", "rest"), Catch::Contains("expression 'grin'") && Catch::Contains("smile"));
}

TEST_CASE("render_face draws a face that fills the picture") {
  const FaceModel& m = default_model();
  const cv::Mat img = render_face(m, m.named_weights("mean", "smile", "aa"), 256, 20, 0, true);
  REQUIRE(img.size() == cv::Size(256, 256));
  cv::Mat gray;
  cv::extractChannel(img, gray, 2);
  const double lit = cv::countNonZero(gray > 60) / static_cast<double>(gray.total());
  INFO("fraction of the picture covered by the face: " << lit);
  CHECK(lit > 0.3);
}
