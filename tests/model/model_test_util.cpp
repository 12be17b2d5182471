#include "model_test_util.h"

#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <filesystem>
#include <random>
#include <set>

namespace facebooth::test {

const ScanSet& default_scans() {
  static const ScanSet s = [] {
    const std::string dir = std::string(FACEBOOTH_CACHE_DIR) + "/mediapipe";
    if (!std::filesystem::exists(dir + "/face_mesh_solution_packed_assets.data"))
      FAIL("no MediaPipe package in " << dir << ": run scripts/setup first");
    return build_default_scan_set(dir);
  }();
  return s;
}
const FaceModel& default_model() {
  static const FaceModel m = FaceModel::build(default_scans());
  return m;
}
const ScanSet& ict_scans() {
  static const ScanSet s = build_ict_scan_set(std::string(FACEBOOTH_SHARED_DIR) + "/face-data/ict");
  return s;
}
const FaceModel& ict_model() {
  static const FaceModel m = FaceModel::build(ict_scans());
  return m;
}

std::string temp_path(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("fb_model_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

void check_reproduces_scans(const ScanSet& s, const FaceModel& m, double tolerance) {
  double worst = 0;
  for (int i = 0; i < s.n_id; ++i)
    for (int e = 0; e < s.n_expr; ++e)
      for (int v = 0; v < s.n_vis; ++v) {
        const Eigen::VectorXf f = m.face(m.scan_weights(i, e, v));
        worst = std::max(worst, static_cast<double>((f - s.data.col(s.column(i, e, v))).cwiseAbs().maxCoeff()));
      }
  INFO("worst coordinate error over all " << s.data.cols() << " scans: " << worst << " cm");
  CHECK(worst < tolerance);
}

namespace {
Eigen::Vector3f at(const ScanSet& s, int32_t v) { return s.data.block<3, 1>(3 * v, 0); }
}  // namespace

void check_annotations(const ScanSet& s, double mirror_tolerance) {
  const auto& t = s.topology;
  const auto& lm = t.landmarks;
  std::set<int32_t> distinct(lm.begin(), lm.end());
  CHECK(distinct.size() == 68);
  for (int32_t v : lm) REQUIRE((v >= 0 && v < s.vertex_count));

  // Left/right landmark pairs mirror each other about x = centre.
  const int pairs[][2] = {{0, 16}, {1, 15}, {2, 14}, {3, 13}, {4, 12}, {5, 11}, {6, 10}, {7, 9},
                          {17, 26}, {18, 25}, {19, 24}, {20, 23}, {21, 22}, {31, 35}, {32, 34},
                          {36, 45}, {37, 44}, {38, 43}, {39, 42}, {40, 47}, {41, 46}, {48, 54},
                          {49, 53}, {50, 52}, {59, 55}, {58, 56}, {60, 64}, {61, 63}, {67, 65}};
  const float eye = (at(s, lm[45]) - at(s, lm[36])).norm();
  const float cx = 0.5f * (at(s, lm[36]).x() + at(s, lm[45]).x());
  double worst = 0;
  for (const auto& p : pairs) {
    const Eigen::Vector3f a = at(s, lm[p[0]]), b = at(s, lm[p[1]]);
    INFO("landmarks " << p[0] << " and " << p[1]);
    CHECK(a.x() < b.x());  // the first of each pair is on the subject's right (−x)
    worst = std::max({worst, static_cast<double>(std::abs((a.x() - cx) + (b.x() - cx)) / eye),
                      static_cast<double>(std::abs(a.y() - b.y()) / eye)});
  }
  INFO("worst mirror asymmetry: " << worst << " of the outer-eye distance");
  CHECK(worst < mirror_tolerance);

  // Features in the right places (model y is up).
  CHECK(at(s, lm[8]).y() < at(s, lm[57]).y());   // chin below the lower lip
  CHECK(at(s, lm[51]).y() < at(s, lm[33]).y());  // upper lip below the nose base
  CHECK(at(s, lm[33]).y() < at(s, lm[27]).y());  // nose base below the bridge
  CHECK(at(s, lm[30]).z() > at(s, lm[39]).z());  // nose tip in front of the eyes
  for (int i = 36; i < 48; ++i) CHECK(at(s, lm[i]).y() > at(s, lm[30]).y());

  // Inner-lip loop: between nose and chin, starts at the right corner, upper lip first.
  REQUIRE(t.inner_lip_loop.size() >= 8);
  for (int32_t v : t.inner_lip_loop) {
    CHECK(at(s, v).y() < at(s, lm[33]).y());
    CHECK(at(s, v).y() > at(s, lm[8]).y());
  }
  CHECK((at(s, t.inner_lip_loop.front()) - at(s, lm[60])).norm() < 0.1f * eye);
  CHECK(std::count(t.inner_lip_loop.begin(), t.inner_lip_loop.end(), t.lower_lip_centre) == 1);
  CHECK(at(s, t.lower_lip_centre).y() <= at(s, lm[62]).y() + 1e-3f);

  // The boundary loop is closed along mesh edges.
  std::set<std::pair<int32_t, int32_t>> edges;
  for (const auto& tri : t.triangles)
    for (int k = 0; k < 3; ++k) edges.insert({std::min(tri[k], tri[(k + 1) % 3]), std::max(tri[k], tri[(k + 1) % 3])});
  REQUIRE(t.boundary_loop.size() > 20);
  for (size_t i = 0; i < t.boundary_loop.size(); ++i) {
    const int32_t a = t.boundary_loop[i], b = t.boundary_loop[(i + 1) % t.boundary_loop.size()];
    CHECK(edges.count({std::min(a, b), std::max(a, b)}) == 1);
  }

  // Regions cover the right landmarks.
  auto has = [&](const std::string& region, int landmark) {
    const auto& r = t.regions.at(region);
    return std::binary_search(r.begin(), r.end(), lm[landmark]);
  };
  for (int32_t v : t.inner_lip_loop) CHECK(std::binary_search(t.regions.at("mouth").begin(), t.regions.at("mouth").end(), v));
  for (int i = 36; i < 48; ++i) {
    CHECK_FALSE(has("mouth", i));
    CHECK(has("eyes", i));
    CHECK(has("eyes-nose", i));
  }
  for (int i = 48; i < 68; ++i) {
    CHECK(has("mouth", i));
    CHECK_FALSE(has("eyes", i));
    CHECK_FALSE(has("eyes-nose", i));
  }
  for (int i = 27; i < 36; ++i) {
    CHECK(has("eyes-nose", i));
    CHECK_FALSE(has("eyes", i));
  }
  CHECK(t.regions.at("face").size() == static_cast<size_t>(s.vertex_count));
}

void check_marker_fit(const FaceModel& m) {
  const std::vector<int32_t> verts(m.topology().landmarks.begin(), m.topology().landmarks.end());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-25, 25);
  for (int trial = 0; trial < 5; ++trial) {
    const double yaw = angle(rng), pitch = 0.5 * angle(rng), roll = 0.4 * angle(rng);
    Pose truth = Pose::frontal(6.0, {320, 240});
    truth.R = truth.R * (Eigen::AngleAxisd(yaw * M_PI / 180, Eigen::Vector3d::UnitY()) *
                         Eigen::AngleAxisd(pitch * M_PI / 180, Eigen::Vector3d::UnitX()) *
                         Eigen::AngleAxisd(roll * M_PI / 180, Eigen::Vector3d::UnitZ()))
                            .toRotationMatrix();
    const Weights w_true = m.scan_weights(trial % m.scans(Attribute::Identity), 1 + trial % 4, (trial + 1) % 5);
    const Eigen::Matrix2Xd markers = project(truth, m.face(w_true), verts);

    // Identity known (as when tracking a sequence): pose, expression and viseme recovered.
    MarkerFitOptions o;
    o.fit_identity = false;
    o.rounds = 10;
    o.ridge = 1e-7f;  // noise-free markers: no prior needed
    Weights start = m.mean();
    start.id = w_true.id;
    const MarkerFit fit = fit_markers(m, verts, markers, o, &start);
    const double rot_err = Eigen::AngleAxisd(fit.pose.R.transpose() * truth.R).angle() * 180 / M_PI;
    // What the pipeline uses is the whole mesh in the image: compare every projected vertex.
    std::vector<int32_t> all(static_cast<size_t>(m.vertex_count()));
    for (int v = 0; v < m.vertex_count(); ++v) all[static_cast<size_t>(v)] = v;
    const Eigen::Matrix2Xd mesh_fit = project(fit.pose, m.face(fit.weights), all);
    const Eigen::Matrix2Xd mesh_true = project(truth, m.face(w_true), all);
    const double mesh_err = (mesh_fit - mesh_true).colwise().norm().mean();
    INFO("trial " << trial << " yaw " << yaw << " pitch " << pitch << " roll " << roll << ": rotation error "
                  << rot_err << " deg, scale " << fit.pose.s << ", reprojection " << fit.rms_px
                  << " px, mean mesh vertex error " << mesh_err << " px (face ~" << 6 * 15 << " px wide)");
    CHECK(rot_err < 1.0);
    CHECK(std::abs(fit.pose.s - truth.s) < 0.02 * truth.s);
    CHECK(fit.rms_px < 0.3);
    CHECK(mesh_err < 1.5);

    // One attribute free, the rest known: its weights themselves are recovered (Eq. 4 on markers).
    Weights wrong = w_true;
    wrong.vis = m.mean_weights(Attribute::Viseme);
    const Eigen::VectorXf vis = fit_attribute_2d(m, Attribute::Viseme, wrong, truth, verts, markers, 1e-9f);
    INFO("viseme weights from markers: error " << (vis - w_true.vis).norm() << " of " << w_true.vis.norm());
    CHECK((vis - w_true.vis).norm() < 1e-2f * w_true.vis.norm());

    // Everything free, from the mean face: the projections are explained.
    MarkerFitOptions free_opt;
    free_opt.rounds = 10;
    const MarkerFit full = fit_markers(m, verts, markers, free_opt);
    const double rot_full = Eigen::AngleAxisd(full.pose.R.transpose() * truth.R).angle() * 180 / M_PI;
    INFO("free identity: rotation error " << rot_full << " deg, reprojection " << full.rms_px << " px");
    CHECK(rot_full < 3.0);
    CHECK(full.rms_px < 1.0);
  }
}

}  // namespace facebooth::test
