#include "pipeline/identity/tfjs_weights.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <nlohmann/json.hpp>

#include "pipeline/common/error.h"

namespace facebooth::identity_internal {

namespace {

namespace fs = std::filesystem;

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, "cannot open for reading");
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

float half_to_float(uint16_t h) {
  const int sign = (h >> 15) & 1, exp = (h >> 10) & 0x1f, mant = h & 0x3ff;
  double v;
  if (exp == 0) v = std::ldexp(mant, -24);                                  // subnormal
  else if (exp == 31) v = mant ? NAN : INFINITY;
  else v = std::ldexp(1024 + mant, exp - 25);
  return static_cast<float>(sign ? -v : v);
}

// Little-endian fixed-width read (TF.js shards are little-endian typed arrays).
template <typename T>
T load(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

}  // namespace

std::vector<TfjsTensor> read_tfjs_weights(const std::string& dir, const std::string& manifest_name) {
  const std::string manifest_path = (fs::path(dir) / manifest_name).string();
  nlohmann::json manifest;
  try {
    manifest = nlohmann::json::parse(read_all(manifest_path));
  } catch (const nlohmann::json::exception& e) {
    throw Error(manifest_path, std::string("not a TF.js weights manifest: ") + e.what());
  }
  if (!manifest.is_array()) throw Error(manifest_path, "not a TF.js weights manifest (expected an array of groups)");
  std::vector<TfjsTensor> out;
  try {
    for (const auto& group : manifest) {
      std::string bytes;
      std::string shards;
      for (const auto& p : group.at("paths")) {
        // A shard is a file beside the manifest, never a path out of its folder.
        const std::string name = p.get<std::string>();
        if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..")
          throw Error(manifest_path, "shard '" + name + "' is not a file name in the manifest's folder");
        const std::string shard = (fs::path(dir) / name).string();
        bytes += read_all(shard);
        shards += (shards.empty() ? "" : ", ") + shard;
      }
      size_t at = 0;
      for (const auto& w : group.at("weights")) {
        TfjsTensor t;
        t.name = w.at("name").get<std::string>();
        // Each dimension 0..2^31, the product below 2^50 (then checked against
        // the shards' size): an absurd shape is refused before anything is allocated.
        size_t n = 1;
        for (const auto& d : w.at("shape")) {
          if (!d.is_number_integer() || d.get<int64_t>() < 0 || d.get<int64_t>() > (int64_t{1} << 31) - 1 ||
              (d.is_number_unsigned() && d.get<uint64_t>() > (uint64_t{1} << 31)))
            throw Error(manifest_path, t.name + ": shape entry " + d.dump().substr(0, 40) + " is not a size");
          t.shape.push_back(d.get<int>());
          const size_t dim = static_cast<size_t>(t.shape.back());
          if (dim != 0 && n > (size_t{1} << 50) / dim) throw Error(manifest_path, t.name + ": shape is absurdly large");
          n *= dim;
        }
        const std::string dtype = w.at("dtype").get<std::string>();
        if (dtype != "float32") throw Error(manifest_path, t.name + ": dtype " + dtype + " (only float32 tensors are read)");
        std::string qdtype;
        double scale = 1, min = 0;
        if (w.contains("quantization")) {
          const auto& q = w.at("quantization");
          qdtype = q.at("dtype").get<std::string>();
          if (qdtype != "float16") {
            scale = q.at("scale").get<double>();
            min = q.at("min").get<double>();
          }
        }
        const size_t width = qdtype.empty() ? 4 : qdtype == "uint8" ? 1 : 2;
        if (!qdtype.empty() && qdtype != "uint8" && qdtype != "uint16" && qdtype != "float16")
          throw Error(manifest_path, t.name + ": unsupported quantization dtype " + qdtype);
        if (n * width > bytes.size() - at)
          throw Error(shards, "shorter than the manifest says (at " + t.name + ")");
        t.values.resize(n);
        const char* p = bytes.data() + at;
        for (size_t i = 0; i < n; ++i) {
          if (qdtype.empty()) t.values[i] = load<float>(p + 4 * i);
          else if (qdtype == "uint8") t.values[i] = static_cast<float>(static_cast<uint8_t>(p[i]) * scale + min);
          else if (qdtype == "uint16") t.values[i] = static_cast<float>(load<uint16_t>(p + 2 * i) * scale + min);
          else t.values[i] = half_to_float(load<uint16_t>(p + 2 * i));
        }
        at += n * width;
        out.push_back(std::move(t));
      }
      if (at != bytes.size())
        throw Error(shards, std::to_string(bytes.size() - at) + " bytes more than the manifest's tensors");
    }
  } catch (const nlohmann::json::exception& e) {
    throw Error(manifest_path, std::string("malformed TF.js weights manifest: ") + e.what());
  }
  return out;
}

}  // namespace facebooth::identity_internal
