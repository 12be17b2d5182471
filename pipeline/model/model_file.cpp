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
    if (pos + n > buf.size()) throw Error(path, "truncated model file (payload ends early)");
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
    m.vertex_count_ = j.at("vertex_count");
    m.source_ = j.at("source");
    m.units_ = j.at("units");
    const auto ranks = j.at("ranks").get<std::vector<int>>();
    const auto scans = j.at("scans").get<std::vector<int>>();
    const auto names = j.at("names").get<std::vector<std::vector<std::string>>>();
    const size_t ntri = j.at("triangles");
    m.topology_.landmarks = j.at("landmarks").get<std::array<int32_t, 68>>();
    m.topology_.inner_lip_loop = j.at("inner_lip_loop").get<std::vector<int32_t>>();
    m.topology_.lower_lip_centre = j.at("lower_lip_centre");
    m.topology_.boundary_loop = j.at("boundary_loop").get<std::vector<int32_t>>();
    m.topology_.regions = j.at("regions").get<std::map<std::string, std::vector<int32_t>>>();
    m.topology_.hole_centres = j.at("hole_centres").get<std::vector<int32_t>>();
    if (ranks.size() != 3 || scans.size() != 3 || names.size() != 3) throw Error(path, "corrupt model header");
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
