// Partial-replacement masks (§5): named regions, a painted PNG, boundary and core, preview.
#include <catch2/catch.hpp>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <unistd.h>

#include "pipeline/align/align.h"
#include "pipeline/common/error.h"
#include "test_face.h"

using namespace facebooth;

namespace {

const Topology& topo() { return test::face_model().topology(); }
size_t K() { return static_cast<size_t>(test::face_model().vertex_count()); }

std::set<int32_t> as_set(const std::vector<uint8_t>& m) {
  std::set<int32_t> s;
  for (size_t v = 0; v < m.size(); ++v)
    if (m[v]) s.insert(static_cast<int32_t>(v));
  return s;
}
bool has_landmarks(const std::vector<uint8_t>& m, int lo, int hi, bool all) {
  for (int i = lo; i <= hi; ++i) {
    const bool in = m[static_cast<size_t>(topo().landmarks[static_cast<size_t>(i)])];
    if (all && !in) return false;
    if (!all && in) return true;
  }
  return all;
}

std::set<std::pair<int32_t, int32_t>> edges() {
  std::set<std::pair<int32_t, int32_t>> e;
  for (const auto& t : topo().triangles)
    for (int i = 0; i < 3; ++i) e.insert({t[i], t[(i + 1) % 3]});
  return e;
}

// Splits a boundary into its loops and checks each is closed along mesh edges with no repeated vertex.
std::vector<std::vector<int32_t>> loops_of(const std::vector<int32_t>& b) {
  const auto e = edges();
  std::vector<std::vector<int32_t>> loops{{}};
  for (size_t i = 0; i < b.size(); ++i) {
    loops.back().push_back(b[i]);
    if (i + 1 < b.size() && !e.count({b[i], b[i + 1]})) loops.push_back({});
  }
  for (const auto& l : loops) {
    REQUIRE(l.size() >= 3);
    REQUIRE(e.count({l.back(), l.front()}));  // closed
    REQUIRE(std::set<int32_t>(l.begin(), l.end()).size() == l.size());
  }
  return loops;
}

// Every masked vertex lies on a triangle whose three vertices are masked.
void check_closed(const std::vector<uint8_t>& m) {
  std::vector<uint8_t> on(m.size(), 0);
  for (const auto& t : topo().triangles)
    if (m[static_cast<size_t>(t[0])] && m[static_cast<size_t>(t[1])] && m[static_cast<size_t>(t[2])])
      for (int32_t v : t) on[static_cast<size_t>(v)] = 1;
  for (size_t v = 0; v < m.size(); ++v)
    if (m[v]) REQUIRE(on[v]);
}

}  // namespace

TEST_CASE("region masks hold the right landmarks and are closed regions") {
  const auto face = region_mask(topo(), "face"), eyes = region_mask(topo(), "eyes"),
             eyes_nose = region_mask(topo(), "eyes-nose"), mouth = region_mask(topo(), "mouth");
  REQUIRE(face.size() == K());
  CHECK(as_set(face).size() == K());

  for (int32_t v : topo().inner_lip_loop) CHECK(mouth[static_cast<size_t>(v)]);
  CHECK(has_landmarks(mouth, 48, 67, true));
  CHECK_FALSE(has_landmarks(mouth, 36, 47, false));

  CHECK(has_landmarks(eyes, 36, 47, true));
  CHECK_FALSE(has_landmarks(eyes, 48, 67, false));

  const auto e = as_set(eyes), en = as_set(eyes_nose);
  CHECK(std::includes(en.begin(), en.end(), e.begin(), e.end()));
  CHECK(has_landmarks(eyes_nose, 27, 35, true));
  CHECK_FALSE(has_landmarks(eyes_nose, 48, 67, false));
  WARN("mask sizes (vertices): face " << as_set(face).size() << ", eyes " << e.size() << ", eyes-nose " << en.size()
                                      << ", mouth " << as_set(mouth).size());
  for (const auto* m : {&face, &eyes, &eyes_nose, &mouth}) check_closed(*m);

  CHECK_THROWS_WITH(region_mask(topo(), "nose"), Catch::StartsWith("mask \"nose\": unknown region"));
}

TEST_CASE("mask boundary: closed loops along mesh edges, the face mask's is the mesh boundary") {
  const auto face_b = mask_boundary(topo(), region_mask(topo(), "face"));
  REQUIRE(loops_of(face_b).size() == 1);
  CHECK(std::set<int32_t>(face_b.begin(), face_b.end()) ==
        std::set<int32_t>(topo().boundary_loop.begin(), topo().boundary_loop.end()));
  CHECK(loops_of(mask_boundary(topo(), region_mask(topo(), "mouth"))).size() == 1);
  CHECK(loops_of(mask_boundary(topo(), region_mask(topo(), "eyes"))).size() == 2);
  // Eyes-nose: the nose joins the two eyes into one region.
  CHECK(loops_of(mask_boundary(topo(), region_mask(topo(), "eyes-nose"))).size() == 1);
}

TEST_CASE("mask core: the vertices min(3, deepest) rings inside, as a plain ring-growing search finds") {
  for (const char* name : {"face", "eyes", "eyes-nose", "mouth"}) {
    const auto m = region_mask(topo(), name);
    const auto b = mask_boundary(topo(), m);
    // Brute force: grow rings from the boundary over every mesh edge.
    std::vector<int> ring(m.size(), -1);
    for (int32_t v : b) ring[static_cast<size_t>(v)] = 0;
    for (int r = 1; r < 100; ++r)
      for (const auto& t : topo().triangles)
        for (int i = 0; i < 3; ++i)
          for (int j = 1; j < 3; ++j)
            if (ring[static_cast<size_t>(t[i])] == r - 1 && ring[static_cast<size_t>(t[(i + j) % 3])] < 0 &&
                m[static_cast<size_t>(t[(i + j) % 3])])
              ring[static_cast<size_t>(t[(i + j) % 3])] = r;
    int deepest = 0;
    for (size_t v = 0; v < m.size(); ++v)
      if (m[v]) deepest = std::max(deepest, ring[v]);
    const int need = std::min(3, deepest);
    std::vector<int32_t> expected;
    for (size_t v = 0; v < m.size(); ++v)
      if (m[v] && ring[v] >= need) expected.push_back(static_cast<int32_t>(v));
    const auto core = mask_core(topo(), m);
    WARN(name << ": core " << core.size() << " of " << as_set(m).size() << " vertices, " << need
              << " rings inside (deepest " << deepest << ")");
    CHECK(core == expected);
    CHECK(need >= 2);
    CHECK(!core.empty());
    const std::set<int32_t> bs(b.begin(), b.end());
    for (int32_t v : core) CHECK((m[static_cast<size_t>(v)] && !bs.count(v)));
    CHECK(mask_core(topo(), m, 1).size() > core.size());
  }
}

TEST_CASE("a PNG disc painted around the mouth picks mouth vertices only") {
  const FaceModel& model = test::face_model();
  const Eigen::VectorXf f = model.face(model.mean());
  const Pose p = Pose::frontal(20, {320, 240});
  const cv::Mat frame(480, 640, CV_8UC3, cv::Scalar(90, 90, 90));
  const AlignedFrame a = align_frame(topo(), f, p, frame, p, frame.size());
  const Eigen::Vector2d centre = project(p, f, {topo().landmarks[62], topo().landmarks[66]}).rowwise().mean();
  const double mouth_w = (project(p, f, {topo().landmarks[54]}) - project(p, f, {topo().landmarks[48]})).norm();
  cv::Mat painted = cv::Mat::zeros(frame.size(), CV_8UC3);
  cv::circle(painted, cv::Point(static_cast<int>(centre.x()), static_cast<int>(centre.y())),
             static_cast<int>(0.45 * mouth_w), cv::Scalar(255, 255, 255), -1);
  const std::string png = (std::filesystem::temp_directory_path() / ("fb_align_mask_" + std::to_string(::getpid()) + ".png")).string();
  REQUIRE(cv::imwrite(png, painted));
  const cv::Mat back = cv::imread(png, cv::IMREAD_UNCHANGED);
  std::filesystem::remove(png);
  const auto m = painted_mask(topo(), back, a.target_xy, a.visible);
  const auto mouth = region_mask(topo(), "mouth");
  const auto picked = as_set(m);
  int outside = 0;
  for (int32_t v : picked) outside += !mouth[static_cast<size_t>(v)];
  WARN("painted disc: " << picked.size() << " vertices, " << outside << " outside the mouth region");
  CHECK(picked.size() > 20);
  CHECK(outside == 0);
  CHECK(has_landmarks(m, 61, 63, true));  // the inner lips (the corners 60, 64 lie outside the disc)
  CHECK(has_landmarks(m, 65, 67, true));
  check_closed(m);
  CHECK(loops_of(mask_boundary(topo(), m)).size() == 1);
  CHECK_THROWS_AS(painted_mask(topo(), back, a.target_xy.leftCols(10), a.visible), Error);
  CHECK_THROWS_AS(painted_mask(topo(), cv::Mat(), a.target_xy, a.visible), Error);
}

TEST_CASE("preview: aligned source inside the masked coverage, the target elsewhere, wireframe on top") {
  const FaceModel& model = test::face_model();
  const Eigen::VectorXf f = model.face(model.mean());
  const Pose p = Pose::frontal(20, {320, 240});
  const cv::Mat source(480, 640, CV_8UC3, cv::Scalar(0, 0, 250)), target(480, 640, CV_8UC3, cv::Scalar(250, 0, 0));
  const AlignedFrame a = align_frame(topo(), f, p, source, p, target.size());
  const auto mouth = region_mask(topo(), "mouth");
  const cv::Mat px = mask_pixels(a, topo(), mouth);
  const cv::Mat out = preview_frame(target, a, topo(), mouth, false);
  const int inside = cv::countNonZero(px);
  CHECK(inside > 500);
  CHECK(inside < 0.3 * cv::countNonZero(a.coverage));
  cv::Mat red;
  cv::inRange(out, cv::Scalar(0, 0, 240), cv::Scalar(10, 10, 255), red);
  CHECK(cv::countNonZero(red ^ px) == 0);  // exactly the masked coverage shows the source
  const cv::Mat wire = preview_frame(target, a, topo(), mouth, true);
  cv::Mat diff;
  cv::absdiff(wire, out, diff);
  cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
  CHECK(cv::countNonZero(diff) > 200);
  CHECK_THROWS_AS(preview_frame(cv::Mat(10, 10, CV_8UC3), a, topo(), mouth, false), Error);
}

TEST_CASE("painted masks are closed: a one-vertex hole is filled, a real hole is kept") {
  const FaceModel& model = test::face_model();
  const Eigen::VectorXf f = model.face(model.mean());
  const Pose p = Pose::frontal(20, {320, 200});
  const cv::Mat frame(480, 640, CV_8UC3, cv::Scalar(90, 90, 90));
  const AlignedFrame a = align_frame(topo(), f, p, frame, p, frame.size());
  const int32_t nose = topo().landmarks[30];
  const cv::Point at(static_cast<int>(std::lround(a.target_xy(0, nose))), static_cast<int>(std::lround(a.target_xy(1, nose))));
  cv::Mat painted(frame.size(), CV_8U, cv::Scalar(255));
  cv::circle(painted, at, 1, cv::Scalar(0), -1);  // misses only the nose-tip vertex
  const auto pin = painted_mask(topo(), painted, a.target_xy, a.visible);
  CHECK(pin[static_cast<size_t>(nose)]);
  CHECK(loops_of(mask_boundary(topo(), pin)).size() == 1);

  painted.setTo(255);
  cv::circle(painted, at, 40, cv::Scalar(0), -1);  // a 2 cm hole around the nose tip
  const auto holed = painted_mask(topo(), painted, a.target_xy, a.visible);
  int inside = 0, kept = 0;
  for (Eigen::Index v = 0; v < a.target_xy.cols(); ++v)
    if (cv::norm(cv::Point2f(a.target_xy(0, v), a.target_xy(1, v)) - cv::Point2f(at)) < 35 && a.visible[static_cast<size_t>(v)])
      ++inside, kept += !holed[static_cast<size_t>(v)];
  CHECK(inside > 4);
  CHECK(kept == inside);
  check_closed(holed);
  CHECK(loops_of(mask_boundary(topo(), holed)).size() == 2);  // the outer loop and the hole's
}
