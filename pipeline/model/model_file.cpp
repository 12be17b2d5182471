// The model file: "FBMODEL\0", u32 version, u64 payload size, u64 XXH64(payload), payload.
// Payload: u64 JSON size, JSON (counts, names, annotations), then little-endian
// arrays: triangles (int32 ×3), per attribute U_i (float, row-major) and mean
// weights, and the core M (R × 3K floats, column-major as held in memory).
#include <xxhash.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/common/paths.h"
#include "pipeline/model/model.h"

namespace facebooth {

namespace {

constexpr char kMagic[8] = {'F', 'B', 'M', 'O', 'D', 'E', 'L', '\0'};

template <typename T>
void put(std::string& out, const T& v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof(T));
}
void put_floats(std::string& out, const float* p, size_t n) {
  out.append(reinterpret_cast<const char*>(p), n * sizeof(float));
}

struct Cursor {
  const std::string& path;
  const std::string& buf;
  size_t pos = 0;
  void need(size_t n) {
    if (n > buf.size() - pos) throw Error(path, "truncated model file (payload ends early)");
  }
  template <typename T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, buf.data() + pos, sizeof(T));
    pos += sizeof(T);
    return v;
  }
  void floats(float* p, size_t n) {
    need(n * sizeof(float));
    std::memcpy(p, buf.data() + pos, n * sizeof(float));
    pos += n * sizeof(float);
  }
};

// An integer field of the header within [lo, hi] (a float, a string or an
// absurd value is a corrupt header, not a conversion with undefined result).
int64_t header_int(const nlohmann::json& v, const std::string& what, int64_t lo, int64_t hi, const std::string& path) {
  if (!v.is_number_integer() || (v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(hi)) ||
      v.get<int64_t>() < lo || v.get<int64_t>() > hi)
    throw Error(path, "corrupt model header (" + what + " is " + v.dump().substr(0, 40) + ", expected " +
                          std::to_string(lo) + ".." + std::to_string(hi) + ")");
  return v.get<int64_t>();
}
// A list of vertex indices, each checked against the vertex count.
std::vector<int32_t> header_indices(const nlohmann::json& v, const std::string& what, int vertex_count,
                                    const std::string& path) {
  if (!v.is_array()) throw Error(path, "corrupt model header (" + what + " is not a list)");
  std::vector<int32_t> out;
  for (const nlohmann::json& i : v) out.push_back(static_cast<int32_t>(header_int(i, what + " vertex", 0, vertex_count - 1, path)));
  return out;
}

std::string hex64(uint64_t h) {
  char s[17];
  std::snprintf(s, sizeof s, "%016llx", static_cast<unsigned long long>(h));
  return s;
}

}  // namespace

std::string FaceModel::payload() const {
  nlohmann::json j;
  j["vertex_count"] = vertex_count_;
  j["source"] = source_;
  j["units"] = units_;
  j["ranks"] = {rank(Attribute::Identity), rank(Attribute::Expression), rank(Attribute::Viseme)};
  j["scans"] = {scans(Attribute::Identity), scans(Attribute::Expression), scans(Attribute::Viseme)};
  j["names"] = {names_[0], names_[1], names_[2]};
  j["triangles"] = topology_.triangles.size();
  j["landmarks"] = topology_.landmarks;
  j["inner_lip_loop"] = topology_.inner_lip_loop;
  j["lower_lip_centre"] = topology_.lower_lip_centre;
  j["boundary_loop"] = topology_.boundary_loop;
  j["regions"] = topology_.regions;
  j["hole_centres"] = topology_.hole_centres;
  const std::string js = j.dump();

  std::string out;
  put<uint64_t>(out, js.size());
  out += js;
  for (const auto& t : topology_.triangles)
    for (int32_t v : t) put<int32_t>(out, v);
  for (int m = 0; m < 3; ++m) {
    const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> u = modes_[m];
    put_floats(out, u.data(), static_cast<size_t>(u.size()));
    put_floats(out, means_[m].data(), static_cast<size_t>(means_[m].size()));
  }
  put_floats(out, core_[0].data(), static_cast<size_t>(core_[0].size()));
  return out;
}

std::string FaceModel::compute_hash() const {
  const std::string body = payload();
  return hex64(XXH64(body.data(), body.size(), 0));
}

void FaceModel::save(const std::string& path) const {
  const std::string body = payload();
  std::string file(kMagic, sizeof kMagic);
  put<uint32_t>(file, kFileVersion);
  put<uint64_t>(file, body.size());
  put<uint64_t>(file, XXH64(body.data(), body.size(), 0));
  file += body;
  write_file_atomically(path, file);
}

FaceModel FaceModel::load(const std::string& path) {
  if (std::filesystem::is_directory(path)) throw Error(path, "is a directory, not a model file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, std::filesystem::exists(path) ? "cannot read model file" : "model file does not exist");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string file = ss.str();
  if (file.empty()) throw Error(path, "empty model file");
  if (file.size() < 28 || std::memcmp(file.data(), kMagic, sizeof kMagic) != 0)
    throw Error(path, "not a facebooth model file (bad magic)");
  uint32_t version;
  uint64_t size, hash;
  std::memcpy(&version, file.data() + 8, 4);
  std::memcpy(&size, file.data() + 12, 8);
  std::memcpy(&hash, file.data() + 20, 8);
  if (version > kFileVersion)
    throw Error(path, "model file version " + std::to_string(version) + " is newer than this facebooth reads (" +
                          std::to_string(kFileVersion) + "); rebuild it or update facebooth");
  if (version != kFileVersion) throw Error(path, "unsupported model file version " + std::to_string(version));
  if (file.size() - 28 < size)
    throw Error(path, "truncated model file (" + std::to_string(file.size() - 28) + " of " + std::to_string(size) +
                          " payload bytes)");
  const std::string body = file.substr(28, size);
  if (XXH64(body.data(), body.size(), 0) != hash) throw Error(path, "corrupt model file (content hash mismatch)");

  Cursor c{path, body};
  const auto jsize = c.get<uint64_t>();
  c.need(jsize);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(body.substr(c.pos, jsize));
  } catch (const std::exception& e) {
    throw Error(path, std::string("corrupt model header: ") + e.what());
  }
  c.pos += jsize;

  FaceModel m;
  try {
    if (!j.is_object()) throw Error(path, "corrupt model header (not a JSON object)");
    // Sizes are checked against the payload before anything is allocated.
    constexpr int64_t kMaxVertices = 10'000'000, kMaxScans = 100'000;
    m.vertex_count_ = static_cast<int>(header_int(j.at("vertex_count"), "vertex_count", 1, kMaxVertices, path));
    m.source_ = j.at("source");
    m.units_ = j.at("units");
    std::vector<int> ranks, scans;
    for (const char* key : {"ranks", "scans"}) {
      const nlohmann::json& a = j.at(key);
      if (!a.is_array() || a.size() != 3) throw Error(path, std::string("corrupt model header (") + key + " is not 3 numbers)");
      for (size_t i = 0; i < 3; ++i)
        (std::string(key) == "ranks" ? ranks : scans).push_back(static_cast<int>(header_int(a[i], key, 1, kMaxScans, path)));
    }
    for (int a = 0; a < 3; ++a)
      if (ranks[static_cast<size_t>(a)] > scans[static_cast<size_t>(a)])
        throw Error(path, "corrupt model header (a rank is larger than its number of scans)");
    const auto names = j.at("names").get<std::vector<std::vector<std::string>>>();
    const size_t ntri = static_cast<size_t>(header_int(j.at("triangles"), "triangles", 0, int64_t{1} << 40, path));
    {
      // Bytes the arrays need, in double: no overflow for absurd counts.
      double need = static_cast<double>(ntri) * 12;
      for (int a = 0; a < 3; ++a)
        need += 4.0 * (static_cast<double>(scans[static_cast<size_t>(a)]) + 1) * ranks[static_cast<size_t>(a)];
      need += 4.0 * ranks[0] * ranks[1] * ranks[2] * 3.0 * m.vertex_count_;
      if (need > static_cast<double>(body.size() - c.pos))
        throw Error(path, "truncated model file (the header's sizes need " + std::to_string(need) + " bytes, " +
                              std::to_string(body.size() - c.pos) + " follow)");
    }
    const int nv = m.vertex_count_;
    const std::vector<int32_t> landmarks = header_indices(j.at("landmarks"), "landmark", nv, path);
    if (landmarks.size() != m.topology_.landmarks.size()) throw Error(path, "corrupt model header (not 68 landmarks)");
    std::copy(landmarks.begin(), landmarks.end(), m.topology_.landmarks.begin());
    m.topology_.inner_lip_loop = header_indices(j.at("inner_lip_loop"), "inner-lip loop", nv, path);
    m.topology_.lower_lip_centre = static_cast<int32_t>(header_int(j.at("lower_lip_centre"), "lower_lip_centre", -1, nv - 1, path));
    m.topology_.boundary_loop = header_indices(j.at("boundary_loop"), "boundary loop", nv, path);
    if (!j.at("regions").is_object()) throw Error(path, "corrupt model header (regions is not an object)");
    for (const auto& [name, list] : j.at("regions").items())
      m.topology_.regions[name] = header_indices(list, "region '" + name + "'", nv, path);
    m.topology_.hole_centres = header_indices(j.at("hole_centres"), "hole centre", nv, path);
    if (names.size() != 3) throw Error(path, "corrupt model header (names is not 3 lists)");
    m.topology_.triangles.resize(ntri);
    for (auto& t : m.topology_.triangles)
      for (auto& v : t) {
        v = c.get<int32_t>();
        if (v < 0 || v >= m.vertex_count_) throw Error(path, "corrupt model file (triangle index out of range)");
      }
    for (int a = 0; a < 3; ++a) {
      m.names_[a] = names[a];
      Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> u(scans[a], ranks[a]);
      c.floats(u.data(), static_cast<size_t>(u.size()));
      m.modes_[a] = u;
      m.means_[a].resize(ranks[a]);
      c.floats(m.means_[a].data(), static_cast<size_t>(ranks[a]));
    }
    m.core_[0].resize(static_cast<Eigen::Index>(ranks[0]) * ranks[1] * ranks[2], 3 * m.vertex_count_);
    c.floats(m.core_[0].data(), static_cast<size_t>(m.core_[0].size()));
    bool finite = m.core_[0].allFinite();
    for (int a = 0; a < 3; ++a) finite = finite && m.modes_[a].allFinite() && m.means_[a].allFinite();
    if (!finite) throw Error(path, "corrupt model file (numbers that are not finite)");
  } catch (const nlohmann::json::exception& e) {
    throw Error(path, std::string("corrupt model header: ") + e.what());
  }
  m.finalize();
  m.hash_ = hex64(hash);
  return m;
}

std::string FaceModel::default_path() {
  if (const char* env = std::getenv("FACEBOOTH_MODEL"); env && *env) return env;
  return find_data_file("default.fbm");
}

}  // namespace facebooth
