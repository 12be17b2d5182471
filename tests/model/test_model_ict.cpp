// The ICT Face Model Light (../shared): only compiled when it exists.
#include <catch2/catch.hpp>

#include "model_test_util.h"

using namespace facebooth;
using namespace facebooth::test;

TEST_CASE("ICT scan set: 16 x 5 x 5, decimated to 1-3 k vertices, landmarks kept") {
  const ScanSet& s = ict_scans();
  INFO(s.vertex_count << " vertices, " << s.topology.triangles.size() << " triangles, boundary loop "
                      << s.topology.boundary_loop.size() << ", inner lip loop " << s.topology.inner_lip_loop.size());
  CHECK(s.n_id == 16);
  CHECK(s.n_expr == 5);
  CHECK(s.n_vis == 5);
  CHECK(s.vertex_count >= 1000);
  CHECK(s.vertex_count <= 3000);
  CHECK(s.topology.hole_centres.size() == 3);  // two eyes and the mouth
  check_annotations(s, 0.02);
}

TEST_CASE("the ICT mesh reaches below the chin") {
  const ScanSet& s = ict_scans();
  float lowest = 1e30f;
  for (int v = 0; v < s.vertex_count; ++v) lowest = std::min(lowest, s.data(3 * v + 1, 0));
  const float chin = s.data(3 * s.topology.landmarks[8] + 1, 0);
  INFO("lowest vertex " << lowest << " cm, chin landmark " << chin << " cm");
  CHECK(lowest < chin - 1.5f);
}

TEST_CASE("untruncated ICT model reproduces every scan to float precision") {
  check_reproduces_scans(ict_scans(), ict_model(), 1e-3);
}

TEST_CASE("ICT: 2D marker fit recovers a known pose and weights") { check_marker_fit(ict_model()); }

TEST_CASE("ICT jawOpen viseme opens the inner-lip loop") {
  const FaceModel& m = ict_model();
  const auto& t = m.topology();
  auto gap = [&](const char* vis) {
    const Eigen::VectorXf f = m.face(m.named_weights("mean", "neutral", vis));
    return f(3 * t.landmarks[62] + 1) - f(3 * t.landmarks[66] + 1);
  };
  INFO("lip gap rest " << gap("rest") << " cm, aa " << gap("aa") << " cm");
  CHECK(gap("aa") > gap("rest") + 0.5f);
}
