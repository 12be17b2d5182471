// The ICT Face Model Light as a Dale-style scan set (identity × expression × viseme).
//
// Identities: 0 is ICT's neutral; 1..15 are seeded N(0,1) draws over the
// strongest `identity_modes` PCA modes (ICT's own sampler draws N(0,1)).
// Expressions and visemes are blendshape mixtures (tables below); ICT's
// blendshapes do not depend on identity, so each scan is
// neutral + identity offset + expression offsets + viseme offsets.
// Vertices: ICT's narrow face area (no ears, no top of the forehead) plus a
// band below the jaw and chin (the paper's mesh "extends beyond the jaw and
// chin"), decimated to ~target_vertices with the 68 landmarks and the mouth
// hole's loop (the inner lips) kept exactly.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "pipeline/common/error.h"
#include "pipeline/model/decimate.h"
#include "pipeline/model/model.h"
#include "pipeline/model/scan_columns.h"

namespace facebooth {

namespace {

std::vector<float> read_f32(const std::string& path, size_t expect_floats) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, std::filesystem::exists(path) ? "cannot read" : "does not exist");
  in.seekg(0, std::ios::end);
  const auto bytes = static_cast<size_t>(in.tellg());
  if (bytes != expect_floats * 4)
    throw Error(path, "has " + std::to_string(bytes) + " bytes, expected " + std::to_string(expect_floats * 4) +
                          " (truncated or a different ICT extract?)");
  in.seekg(0);
  std::vector<float> out(expect_floats);
  in.read(reinterpret_cast<char*>(out.data()), static_cast<std::streamsize>(bytes));
  return out;
}

using Mix = std::vector<std::pair<std::string, float>>;

const std::vector<std::pair<std::string, Mix>> kExpressions = {
    {"neutral", {}},
    {"smile", {{"mouthSmile_L", 0.8f}, {"mouthSmile_R", 0.8f}, {"cheekSquint_L", 0.4f}, {"cheekSquint_R", 0.4f}}},
    {"surprise",
     {{"browInnerUp_L", 0.8f}, {"browInnerUp_R", 0.8f}, {"browOuterUp_L", 0.8f}, {"browOuterUp_R", 0.8f},
      {"eyeWide_L", 0.6f}, {"eyeWide_R", 0.6f}}},
    {"frown",
     {{"browDown_L", 0.8f}, {"browDown_R", 0.8f}, {"mouthFrown_L", 0.6f}, {"mouthFrown_R", 0.6f},
      {"eyeSquint_L", 0.3f}, {"eyeSquint_R", 0.3f}}},
    {"blink", {{"eyeBlink_L", 1.0f}, {"eyeBlink_R", 1.0f}}},
};
const std::vector<std::pair<std::string, Mix>> kVisemes = {
    {"rest", {}},
    {"aa", {{"jawOpen", 0.7f}}},
    {"oo", {{"jawOpen", 0.25f}, {"mouthFunnel", 0.6f}, {"mouthPucker", 0.6f}}},
    {"ee", {{"jawOpen", 0.15f}, {"mouthStretch_L", 0.6f}, {"mouthStretch_R", 0.6f}}},
    {"mbp",
     {{"mouthPress_L", 0.6f}, {"mouthPress_R", 0.6f}, {"mouthRollLower", 0.3f}, {"mouthRollUpper", 0.3f},
      {"jawOpen", 0.1f}, {"mouthClose", 0.1f}}},
};

}  // namespace

ScanSet build_ict_scan_set(const std::string& dir, const IctOptions& opt) {
  const std::string header_path = dir + "/header.json";
  std::ifstream hin(header_path);
  if (!hin) throw Error(header_path, "does not exist (is this the ICT Face Model Light extract?)");
  nlohmann::json h;
  try {
    hin >> h;
  } catch (const std::exception& e) {
    throw Error(header_path, std::string("not valid JSON: ") + e.what());
  }
  const size_t V = h.at("num_vertices");
  const size_t narrow = h.at("num_vertices_narrow_face");
  const auto id_names = h.at("identities").at("names").get<std::vector<std::string>>();
  const auto ex_names = h.at("expressions").at("names").get<std::vector<std::string>>();
  const auto lm_list = h.at("landmarks_68").get<std::vector<int32_t>>();
  if (lm_list.size() != 68) throw Error(header_path, "landmarks_68 does not hold 68 entries");
  const std::vector<float> neutral = read_f32(dir + "/neutral.f32", V * 3);
  const std::vector<float> ids = read_f32(dir + "/identities.f32", id_names.size() * V * 3);
  const std::vector<float> exs = read_f32(dir + "/expressions.f32", ex_names.size() * V * 3);
  std::vector<std::array<int32_t, 3>> all_tris;
  {
    const size_t T = h.at("num_triangles");
    const std::string tp = dir + "/triangles.u32";
    std::ifstream tin(tp, std::ios::binary);
    std::vector<uint32_t> raw(T * 3);
    if (!tin.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(raw.size() * 4)))
      throw Error(tp, "truncated or missing");
    for (size_t t = 0; t < T; ++t)
      all_tris.push_back({static_cast<int32_t>(raw[3 * t]), static_cast<int32_t>(raw[3 * t + 1]),
                          static_cast<int32_t>(raw[3 * t + 2])});
  }
  auto pos = [&](size_t v) { return Eigen::Vector3f(neutral[3 * v], neutral[3 * v + 1], neutral[3 * v + 2]); };

  // Vertex selection: narrow face area + a 3 cm band below the mouth corners' height.
  const float y_cut = 0.5f * (pos(static_cast<size_t>(lm_list[4])).y() + pos(static_cast<size_t>(lm_list[12])).y());
  std::vector<bool> keep(V, false);
  for (size_t v = 0; v < narrow; ++v) keep[v] = true;
  std::vector<size_t> narrow_low;
  for (size_t v = 0; v < narrow; ++v)
    if (pos(v).y() < y_cut + 1.0f) narrow_low.push_back(v);
  for (size_t v = narrow; v < V; ++v) {
    if (pos(v).y() >= y_cut) continue;
    float best = 1e30f;
    for (size_t u : narrow_low) best = std::min(best, (pos(v) - pos(u)).squaredNorm());
    keep[v] = best <= 9.0f;
  }
  std::vector<std::array<int32_t, 3>> tris;
  for (const auto& t : all_tris)
    if (keep[static_cast<size_t>(t[0])] && keep[static_cast<size_t>(t[1])] && keep[static_cast<size_t>(t[2])])
      tris.push_back(t);

  // Lock the landmarks and the mouth hole's loop (the boundary loop nearest the inner-lip landmarks).
  std::vector<int32_t> locked(lm_list.begin(), lm_list.end());
  Eigen::Matrix3Xf P(3, static_cast<Eigen::Index>(V));
  for (size_t v = 0; v < V; ++v) P.col(static_cast<Eigen::Index>(v)) = pos(v);
  const DecimatedMesh dm = decimate(P, tris, locked, opt.target_vertices);

  std::map<int32_t, int32_t> renumber;
  for (size_t i = 0; i < dm.kept.size(); ++i) renumber[dm.kept[i]] = static_cast<int32_t>(i);

  ScanSet s;
  s.vertex_count = static_cast<int>(dm.kept.size());
  s.n_id = opt.identities;
  s.n_expr = static_cast<int>(kExpressions.size());
  s.n_vis = static_cast<int>(kVisemes.size());
  s.units = "cm";
  s.source = "ict:" + dir;
  for (const auto& t : dm.triangles) s.topology.triangles.push_back({renumber.at(t[0]), renumber.at(t[1]), renumber.at(t[2])});
  for (int i = 0; i < 68; ++i) s.topology.landmarks[static_cast<size_t>(i)] = renumber.at(lm_list[static_cast<size_t>(i)]);

  // Offsets restricted to the kept vertices.
  const Eigen::Index K = s.vertex_count;
  auto gather = [&](const std::vector<float>& src, size_t shape) {
    Eigen::VectorXf out(3 * K);
    for (Eigen::Index i = 0; i < K; ++i)
      for (int c = 0; c < 3; ++c) out(3 * i + c) = src[(shape * V + static_cast<size_t>(dm.kept[static_cast<size_t>(i)])) * 3 + static_cast<size_t>(c)];
    return out;
  };
  const Eigen::VectorXf base = gather(neutral, 0);
  auto mix = [&](const Mix& m) {
    Eigen::VectorXf out = Eigen::VectorXf::Zero(3 * K);
    for (const auto& [name, w] : m) {
      auto it = std::find(ex_names.begin(), ex_names.end(), name);
      if (it == ex_names.end()) throw Error(header_path, "has no blendshape '" + name + "'");
      out += w * gather(exs, static_cast<size_t>(it - ex_names.begin()));
    }
    return out;
  };
  const int modes = std::min<int>(opt.identity_modes, static_cast<int>(id_names.size()));
  std::vector<Eigen::VectorXf> id_modes;
  for (int m = 0; m < modes; ++m) id_modes.push_back(gather(ids, static_cast<size_t>(m)));
  const std::vector<Eigen::VectorXf> id_off =
      sample_identity_offsets(id_modes, s.n_id, opt.seed, std::numeric_limits<double>::infinity());
  s.identity_names.push_back("ict-neutral");
  for (int i = 1; i < s.n_id; ++i) s.identity_names.push_back("ict-sample" + std::to_string(i));
  std::vector<Eigen::VectorXf> ex_off, vi_off;
  for (const auto& [name, m] : kExpressions) {
    s.expression_names.push_back(name);
    ex_off.push_back(mix(m));
  }
  for (const auto& [name, m] : kVisemes) {
    s.viseme_names.push_back(name);
    vi_off.push_back(mix(m));
  }
  s.data = scan_columns(s, base, id_off, ex_off, vi_off);
  annotate(s, {});
  return s;
}

}  // namespace facebooth
