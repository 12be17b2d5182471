#include "pipeline/model/mediapipe_mesh.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "pipeline/common/error.h"

namespace facebooth::mediapipe {

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw Error(path, std::filesystem::exists(path) ? "cannot read" : "does not exist (run scripts/setup to fetch @mediapipe/face_mesh)");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Minimal protobuf wire-format reader.
struct Wire {
  const std::string& where;
  const unsigned char* p;
  const unsigned char* end;
  uint64_t varint() {
    uint64_t r = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (p >= end) throw Error(where, "truncated protobuf (varint)");
      const unsigned char c = *p++;
      r |= static_cast<uint64_t>(c & 0x7f) << shift;
      if (c < 0x80) return r;
    }
    throw Error(where, "bad protobuf varint");
  }
  Wire sub(uint64_t len) {
    if (static_cast<uint64_t>(end - p) < len) throw Error(where, "truncated protobuf (field)");
    Wire w{where, p, p + len};
    p += len;
    return w;
  }
  void skip(int wire_type) {
    switch (wire_type) {
      case 0: varint(); break;
      case 1: sub(8); break;
      case 2: sub(varint()); break;
      case 5: sub(4); break;
      default: throw Error(where, "unsupported protobuf wire type " + std::to_string(wire_type));
    }
  }
};

// Mesh3d: 3 = vertex_buffer (float, packed or not), 4 = index_buffer (uint32).
void parse_mesh(Wire w, std::vector<float>& vb, std::vector<uint32_t>& ib) {
  while (w.p < w.end) {
    const uint64_t key = w.varint();
    const int field = static_cast<int>(key >> 3), type = static_cast<int>(key & 7);
    if (field == 3 && type == 2) {
      Wire s = w.sub(w.varint());
      while (s.p + 4 <= s.end) {
        float f;
        std::memcpy(&f, s.p, 4);
        s.p += 4;
        vb.push_back(f);
      }
    } else if (field == 3 && type == 5) {
      Wire s = w.sub(4);
      float f;
      std::memcpy(&f, s.p, 4);
      vb.push_back(f);
    } else if (field == 4 && type == 0) {
      ib.push_back(static_cast<uint32_t>(w.varint()));
    } else if (field == 4 && type == 2) {
      Wire s = w.sub(w.varint());
      while (s.p < s.end) ib.push_back(static_cast<uint32_t>(s.varint()));
    } else {
      w.skip(type);
    }
  }
}

std::vector<std::array<int32_t, 2>> parse_pairs(const std::string& text) {
  std::vector<std::array<int32_t, 2>> out;
  static const std::regex pair_re(R"(\[\s*(\d+)\s*,\s*(\d+)\s*\])");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), pair_re); it != std::sregex_iterator(); ++it)
    try {
      out.push_back({std::stoi((*it)[1]), std::stoi((*it)[2])});
    } catch (const std::exception&) {  // out_of_range
      out.push_back({-1, -1});         // refused by the caller as an index out of range
    }
  return out;
}

}  // namespace

CanonicalMesh load_canonical_mesh(const std::string& dir) {
  const std::string loader_path = dir + "/face_mesh_solution_packed_assets_loader.js";
  const std::string data_path = dir + "/face_mesh_solution_packed_assets.data";
  const std::string js_path = dir + "/face_mesh.js";
  const std::string loader = slurp(loader_path);
  std::smatch m;
  static const std::regex entry_re(
      R"re("filename"\s*:\s*"[^"]*geometry_pipeline_metadata_landmarks\.binarypb"\s*,\s*"start"\s*:\s*(\d+)\s*,\s*"end"\s*:\s*(\d+))re");
  if (!std::regex_search(loader, m, entry_re))
    throw Error(loader_path, "no geometry_pipeline_metadata_landmarks.binarypb entry (unexpected package version?)");
  size_t start = 0, stop = 0;
  try {
    start = std::stoul(m[1]);
    stop = std::stoul(m[2]);
  } catch (const std::exception&) {  // out_of_range: more digits than a size holds
    throw Error(loader_path, "mesh offsets out of range");
  }
  const std::string data = slurp(data_path);
  if (stop > data.size() || start >= stop) throw Error(data_path, "truncated packed assets (mesh offsets out of range)");
  const std::string pb = data.substr(start, stop - start);

  std::vector<float> vb;
  std::vector<uint32_t> ib;
  Wire top{data_path, reinterpret_cast<const unsigned char*>(pb.data()),
           reinterpret_cast<const unsigned char*>(pb.data()) + pb.size()};
  while (top.p < top.end) {
    const uint64_t key = top.varint();
    const int field = static_cast<int>(key >> 3), type = static_cast<int>(key & 7);
    if (field == 1 && type == 2) {
      parse_mesh(top.sub(top.varint()), vb, ib);  // canonical_mesh
    } else {
      top.skip(type);
    }
  }
  if (vb.size() % 5 != 0 || vb.size() / 5 < 468 || ib.size() % 3 != 0 || ib.empty())
    throw Error(data_path, "canonical mesh has an unexpected layout (" + std::to_string(vb.size()) + " floats, " +
                               std::to_string(ib.size()) + " indices)");
  CanonicalMesh mesh;
  const Eigen::Index n = static_cast<Eigen::Index>(vb.size() / 5);
  mesh.vertices.resize(3, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) mesh.vertices(c, i) = vb[5 * i + c];
  for (size_t t = 0; t < ib.size(); t += 3) {
    for (int c = 0; c < 3; ++c)
      if (ib[t + c] >= static_cast<uint32_t>(n)) throw Error(data_path, "triangle index out of range");
    mesh.triangles.push_back({static_cast<int32_t>(ib[t]), static_cast<int32_t>(ib[t + 1]), static_cast<int32_t>(ib[t + 2])});
  }

  // Contours: P("FACEMESH_LIPS",hc) … hc=[[61,146],…]. Values may be inline arrays.
  const std::string js = slurp(js_path);
  const std::pair<const char*, const char*> names[] = {
      {"FACEMESH_LIPS", "lips"},           {"FACEMESH_LEFT_EYE", "left_eye"},
      {"FACEMESH_RIGHT_EYE", "right_eye"}, {"FACEMESH_LEFT_EYEBROW", "left_eyebrow"},
      {"FACEMESH_RIGHT_EYEBROW", "right_eyebrow"}, {"FACEMESH_FACE_OVAL", "face_oval"}};
  for (const auto& [js_name, name] : names) {
    const std::regex ref_re(std::string(R"(\")") + js_name + R"(\"\s*,\s*([A-Za-z_$][\w$]*|\[))");
    std::smatch r;
    if (!std::regex_search(js, r, ref_re)) throw Error(js_path, std::string("no ") + js_name + " contour");
    size_t at;
    if (r[1] == "[") {
      at = static_cast<size_t>(r.position(1));
    } else {
      const std::regex def_re(std::string(R"((?:^|[^\w$]))") + r[1].str() + R"(\s*=\s*\[\[)");
      std::smatch d;
      if (!std::regex_search(js, d, def_re)) throw Error(js_path, std::string("no definition of ") + js_name);
      at = static_cast<size_t>(d.position(0) + d.length(0) - 2);
    }
    const size_t close = js.find("]]", at);
    if (close == std::string::npos) throw Error(js_path, std::string("unterminated ") + js_name);
    mesh.contours[name] = parse_pairs(js.substr(at, close + 2 - at));
    if (mesh.contours[name].empty()) throw Error(js_path, std::string("empty ") + js_name);
    for (const auto& pair : mesh.contours[name])
      for (int32_t v : pair)
        if (v < 0 || v >= n) throw Error(js_path, std::string(js_name) + ": vertex index out of range");
  }
  return mesh;
}

}  // namespace facebooth::mediapipe
