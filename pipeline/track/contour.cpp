// Jaw contour candidates and flow-vertex selection (see track_internal.h).
#include <algorithm>
#include <cmath>
#include <limits>

#include "pipeline/track/track_internal.h"

namespace facebooth::track_detail {

namespace {
Eigen::Vector3d vertex(const Eigen::VectorXf& f, int32_t v) { return f.segment<3>(3 * v).cast<double>(); }
}  // namespace

JawContour::JawContour(const FaceModel& model) {
  const Topology& topo = model.topology();
  fixed_ = topo.landmarks;
  const Eigen::VectorXf mean = model.face(model.mean());
  // Face height: brow (landmark 19/24) to chin (8); strips are ±4 % of it.
  const double height =
      (vertex(mean, topo.landmarks[19]) - vertex(mean, topo.landmarks[8])).norm() + 1e-9;
  const double band = 0.04 * height;
  const double mid_x = 0.5 * (vertex(mean, topo.landmarks[0]).x() + vertex(mean, topo.landmarks[16]).x());
  std::vector<char> excluded(static_cast<size_t>(model.vertex_count()), 0);
  for (int32_t v : topo.hole_centres) excluded[static_cast<size_t>(v)] = 1;
  for (int j = 0; j < kNumLandmarks; ++j) {
    candidates_[j] = {fixed_[j]};
    side_[j] = 0;
    if (j > 16 || (j >= 6 && j <= 10)) continue;
    const Eigen::Vector3d pj = vertex(mean, fixed_[j]);
    const int side = pj.x() < mid_x ? -1 : 1;
    const double reach = std::abs(pj.x() - mid_x);
    for (int v = 0; v < model.vertex_count(); ++v) {
      if (excluded[static_cast<size_t>(v)] || v == fixed_[j]) continue;
      const Eigen::Vector3d p = vertex(mean, v);
      const double dx = (p.x() - mid_x) * side;
      if (std::abs(p.y() - pj.y()) > band || dx < 0.3 * reach || dx > reach) continue;
      candidates_[j].push_back(v);
    }
    side_[j] = side;
  }
}

std::array<int32_t, kNumLandmarks> JawContour::vertices(const Pose& pose, const Eigen::VectorXf& face) const {
  std::array<int32_t, kNumLandmarks> out = fixed_;
  // The face's own x-axis in the image: where "outwards" points for each side.
  const Eigen::Vector2d ax = (pose.R * Eigen::Vector3d::UnitX()).head<2>();
  const double axn = ax.norm();
  if (!(axn > 1e-9)) return out;
  for (int j = 0; j < kNumLandmarks; ++j) {
    if (side_[j] == 0 || candidates_[j].size() < 2) continue;
    const Eigen::Vector2d u = side_[j] * ax / axn;
    double best = -std::numeric_limits<double>::infinity();
    for (int32_t v : candidates_[j]) {
      const double score = u.dot((pose.R * vertex(face, v)).head<2>());
      if (score > best) {
        best = score;
        out[j] = v;
      }
    }
  }
  return out;
}

FlowVertices choose_flow_vertices(const FaceModel& model, int n) {
  const Topology& topo = model.topology();
  const int K = model.vertex_count();
  const Eigen::VectorXf mean = model.face(model.mean());
  std::vector<char> ok(static_cast<size_t>(K), 1);
  for (int32_t v : topo.boundary_loop) ok[static_cast<size_t>(v)] = 0;
  for (int32_t v : topo.hole_centres) ok[static_cast<size_t>(v)] = 0;
  for (int32_t v : topo.inner_lip_loop) ok[static_cast<size_t>(v)] = 0;
  // Vertex normals of the mean face (area-weighted, outwards = +z on the front).
  Eigen::Matrix3Xd normals = Eigen::Matrix3Xd::Zero(3, K);
  for (const auto& t : topo.triangles) {
    const Eigen::Vector3d a = vertex(mean, t[0]), b = vertex(mean, t[1]), c = vertex(mean, t[2]);
    const Eigen::Vector3d nrm = (b - a).cross(c - a);
    for (int32_t v : t) normals.col(v) += nrm;
  }
  for (int v = 0; v < K; ++v) {
    const double len = normals.col(v).norm();
    if (len > 0) normals.col(v) /= len;
    if (normals(2, v) < 0.3) ok[static_cast<size_t>(v)] = 0;  // rim and sides: flow is unreliable there
  }
  // Farthest-point sampling from the nose tip (landmark 30).
  FlowVertices out;
  std::vector<double> dist(static_cast<size_t>(K), std::numeric_limits<double>::infinity());
  int32_t next = topo.landmarks[30];
  for (int i = 0; i < n; ++i) {
    if (next < 0) break;
    out.vertices.push_back(next);
    const Eigen::Vector3d p = vertex(mean, next);
    double far = -1;
    int32_t far_v = -1;
    for (int v = 0; v < K; ++v) {
      if (!ok[static_cast<size_t>(v)]) continue;
      dist[static_cast<size_t>(v)] = std::min(dist[static_cast<size_t>(v)], (vertex(mean, v) - p).norm());
      if (dist[static_cast<size_t>(v)] > far) {
        far = dist[static_cast<size_t>(v)];
        far_v = v;
      }
    }
    if (far <= 0) break;
    next = far_v;
  }
  out.normals.resize(3, static_cast<Eigen::Index>(out.vertices.size()));
  for (size_t i = 0; i < out.vertices.size(); ++i) out.normals.col(static_cast<Eigen::Index>(i)) = normals.col(out.vertices[i]);
  return out;
}

}  // namespace facebooth::track_detail
