#include "pipeline/model/decimate.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModEdgeLengthT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <algorithm>

#include "pipeline/common/error.h"

namespace facebooth {

using Mesh = OpenMesh::TriMesh_ArrayKernelT<>;

DecimatedMesh decimate(const Eigen::Matrix3Xf& positions, const std::vector<std::array<int32_t, 3>>& triangles,
                       const std::vector<int32_t>& locked, int target_vertices) {
  Mesh mesh;
  OpenMesh::VPropHandleT<int32_t> original;
  mesh.add_property(original);
  std::vector<Mesh::VertexHandle> vh(static_cast<size_t>(positions.cols()));
  std::vector<bool> used(vh.size(), false);
  for (const auto& t : triangles)
    for (int32_t v : t) used[static_cast<size_t>(v)] = true;
  for (size_t i = 0; i < vh.size(); ++i) {
    if (!used[i]) continue;
    vh[i] = mesh.add_vertex(Mesh::Point(positions(0, static_cast<Eigen::Index>(i)), positions(1, static_cast<Eigen::Index>(i)),
                                        positions(2, static_cast<Eigen::Index>(i))));
    mesh.property(original, vh[i]) = static_cast<int32_t>(i);
  }
  for (const auto& t : triangles)
    if (!mesh.add_face(vh[t[0]], vh[t[1]], vh[t[2]]).is_valid())
      throw Error("decimate", "input mesh is not manifold near vertex " + std::to_string(t[0]));

  mesh.request_vertex_status();
  mesh.request_edge_status();
  mesh.request_face_status();
  mesh.request_face_normals();
  mesh.update_face_normals();
  for (int32_t v : locked) mesh.status(vh[static_cast<size_t>(v)]).set_locked(true);
  for (auto v : mesh.vertices())
    if (mesh.is_boundary(v)) mesh.status(v).set_locked(true);

  OpenMesh::Decimater::DecimaterT<Mesh> dec(mesh);
  OpenMesh::Decimater::ModEdgeLengthT<Mesh>::Handle length;
  OpenMesh::Decimater::ModNormalFlippingT<Mesh>::Handle flipping;
  dec.add(length);
  dec.add(flipping);
  dec.module(length).set_binary(false);  // the priority: shortest edge first
  dec.module(length).set_edge_length(1e6f);
  dec.module(flipping).set_max_normal_deviation(60.0f);
  if (!dec.initialize()) throw Error("decimate", "cannot initialise OpenMesh decimater");
  dec.decimate_to(static_cast<size_t>(std::max(target_vertices, 4)));
  mesh.garbage_collection();

  DecimatedMesh out;
  for (auto v : mesh.vertices()) out.kept.push_back(mesh.property(original, v));
  std::sort(out.kept.begin(), out.kept.end());
  for (auto f : mesh.faces()) {
    std::array<int32_t, 3> t{};
    int k = 0;
    for (auto v : mesh.fv_range(f)) t[static_cast<size_t>(k++)] = mesh.property(original, v);
    out.triangles.push_back(t);
  }
  return out;
}

}  // namespace facebooth
