#include "fuzz/tiny_model.h"

#include <cmath>

namespace facebooth::fuzz {

ScanSet tiny_scan_set() {
  ScanSet s;
  const int cols = 9, rows = 8;  // a 9 x 8 grid of vertices
  s.vertex_count = cols * rows;
  s.n_id = 2;
  s.n_expr = 2;
  s.n_vis = 1;
  s.data.resize(3 * s.vertex_count, s.n_id * s.n_expr * s.n_vis);
  for (int c = 0; c < s.data.cols(); ++c)
    for (int v = 0; v < s.vertex_count; ++v) {
      const float x = static_cast<float>(v % cols) - 4, y = static_cast<float>(v / cols) - 3.5f;
      s.data(3 * v, c) = x * (1 + 0.1f * static_cast<float>(c));
      s.data(3 * v + 1, c) = y;
      s.data(3 * v + 2, c) = 2 - 0.05f * (x * x + y * y) + 0.2f * static_cast<float>(c % 2) * std::sin(x);
    }
  for (int y = 0; y + 1 < rows; ++y)
    for (int x = 0; x + 1 < cols; ++x) {
      const int a = y * cols + x, b = a + 1, c = a + cols, d = c + 1;
      s.topology.triangles.push_back({a, b, d});
      s.topology.triangles.push_back({a, d, c});
    }
  for (int i = 0; i < 68; ++i) s.topology.landmarks[static_cast<size_t>(i)] = i;
  s.topology.inner_lip_loop = {30, 31, 32, 41, 40, 39};
  s.topology.lower_lip_centre = 40;
  for (int x = 0; x < cols; ++x) s.topology.boundary_loop.push_back(x);
  for (int y = 1; y < rows; ++y) s.topology.boundary_loop.push_back(y * cols + cols - 1);
  s.topology.regions = {{"face", {10, 11, 12, 19, 20, 21}}, {"mouth", {30, 31, 32}}, {"eyes", {11}}, {"eyes-nose", {11, 20}}};
  s.topology.hole_centres = {};
  s.identity_names = {"a", "b"};
  s.expression_names = {"neutral", "smile"};
  s.viseme_names = {"rest"};
  s.source = "fuzz:tiny";
  s.units = "cm";
  return s;
}

const FaceModel& tiny_model() {
  static const FaceModel m = FaceModel::build(tiny_scan_set());
  return m;
}

}  // namespace facebooth::fuzz
