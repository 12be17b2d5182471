// The shot manifest: TOML or JSON, checked whole before anything runs (manifest.h).
#include "firmware-app/batch/manifest.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include "pipeline/colour/colour.h"
#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"
#include "pipeline/common/same_file.h"
#include "pipeline/model/model.h"
#include "pipeline/replay/replay.h"

namespace facebooth::batch {

namespace fs = std::filesystem;
using nlohmann::json;

bool ShotOptions::painted_mask() const {
  return mask.size() > 4 && mask.compare(mask.size() - 4, 4, ".png") == 0;
}

std::string ShotOptions::canonical() const {
  std::ostringstream s;
  s << "mask=" << mask << "\nretime=" << retime << "\naudio=" << audio << "\nmethod=" << method << "\ncolour="
    << colour << "\nmembrane=" << membrane << "\ncore_rings=" << core_rings << "\ncrf=" << crf
    << "\nquality_stride=" << quality_stride << "\nquality=" << quality << "\n";
  return s.str();
}

std::string model_path(const ShotOptions& o) { return o.model.empty() ? FaceModel::default_path() : o.model; }

std::string Manifest::results_path() const { return (fs::path(work_dir) / "results.json").string(); }
std::string Manifest::logs_dir() const { return (fs::path(work_dir) / "logs").string(); }

const Shot& Manifest::shot(const std::string& id) const {
  for (const Shot& s : shots)
    if (s.id == id) return s;
  throw Error(path, "no shot '" + id + "'");
}

namespace {
std::string joined(const std::string& manifest, const std::vector<std::string>& problems) {
  std::string m = manifest + ": " + std::to_string(problems.size()) + (problems.size() == 1 ? " problem" : " problems");
  for (size_t i = 0; i < problems.size(); ++i) m += (i ? "; " : " (") + problems[i];
  return m + (problems.empty() ? "" : ")");
}
}  // namespace

ManifestError::ManifestError(const std::string& manifest, std::vector<std::string> problems)
    : Error(joined(manifest, problems)), problems_(std::move(problems)) {}

namespace {

// TOML → the JSON form, so both spellings are checked by one reader.
json to_json(const toml::node& n) {
  if (const auto* t = n.as_table()) {
    json o = json::object();
    for (auto&& [k, v] : *t) o[std::string(k.str())] = to_json(v);
    return o;
  }
  if (const auto* a = n.as_array()) {
    json o = json::array();
    for (auto&& v : *a) o.push_back(to_json(v));
    return o;
  }
  if (const auto* s = n.as_string()) return s->get();
  if (const auto* i = n.as_integer()) return i->get();
  if (const auto* f = n.as_floating_point()) return f->get();
  if (const auto* b = n.as_boolean()) return b->get();
  return "(a TOML date or time)";  // no key takes one: the string check names the key
}

json read_document(const std::string& path) {
  const std::string ext = fs::path(path).extension().string();
  if (!fs::is_regular_file(path)) throw Error(path, "manifest does not exist");
  if (ext == ".toml") {
    try {
      return to_json(toml::parse_file(path));
    } catch (const toml::parse_error& e) {
      const auto& b = e.source().begin;
      throw Error(path + ":" + std::to_string(b.line) + ":" + std::to_string(b.column),
                  "not valid TOML (" + std::string(e.description()) + ")");
    }
  }
  if (ext == ".json") {
    std::ifstream in(path);
    if (!in) throw Error(path, "cannot read the manifest");
    try {
      return json::parse(in);
    } catch (const json::exception& e) {
      throw Error(path, std::string("not valid JSON (") + e.what() + ")");
    }
  }
  throw Error(path, "a manifest is a .toml or .json file");
}

bool safe_id(const std::string& id) {
  if (id.empty() || id.size() > 128 || id[0] == '.') return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' ||
           c == '-';
  });
}

class Checker {
 public:
  Checker(std::string path, fs::path base) : path_(std::move(path)), base_(std::move(base)) {}

  void problem(const std::string& where, const std::string& what) {
    problems_.push_back(path_ + ": " + (where.empty() ? "" : where + ": ") + what);
  }
  bool ok() const { return problems_.empty(); }
  [[noreturn]] void fail() const { throw ManifestError(path_, problems_); }
  std::string absolute(const std::string& p) const {
    return (fs::path(p).is_absolute() ? fs::path(p) : base_ / p).lexically_normal().string();
  }

  // A string key, or nothing (absent) — a wrong type is a problem.
  bool str(const json& o, const char* key, const std::string& where, std::string& out) {
    if (!o.contains(key)) return false;
    if (!o.at(key).is_string()) {
      problem(where, std::string("'") + key + "' must be a string");
      return false;
    }
    out = o.at(key).get<std::string>();
    return true;
  }
  void integer(const json& o, const char* key, const std::string& where, int lo, int hi, int& out) {
    if (!o.contains(key)) return;
    const json& v = o.at(key);
    if (!v.is_number_integer() || (v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(hi)) ||
        v.get<int64_t>() < lo || v.get<int64_t>() > hi) {
      problem(where, std::string("'") + key + "' must be an integer in [" + std::to_string(lo) + ", " +
                         std::to_string(hi) + "]");
      return;
    }
    out = static_cast<int>(v.get<int64_t>());
  }

  // The option keys of [defaults] and of a shot, over `o`.
  void options(const json& o, const std::string& where, ShotOptions& opt) {
    std::string s;
    if (str(o, "mask", where, s)) {
      static const std::set<std::string> regions{"face", "eyes", "eyes-nose", "mouth"};
      ShotOptions t;
      t.mask = s;
      if (t.painted_mask()) {
        opt.mask = absolute(s);
        if (!fs::is_regular_file(opt.mask)) problem(where, "painted mask " + opt.mask + " does not exist");
      } else if (regions.count(s)) {
        opt.mask = s;
      } else {
        problem(where, "mask '" + s + "': expected face, eyes, eyes-nose, mouth or a .png file");
      }
    }
    auto parsed = [&](const char* key, std::string& field, auto parse) {
      std::string v;
      if (!str(o, key, where, v)) return;
      try {
        (void)parse(v);
        field = v;
      } catch (const Error& e) {
        problem(where, e.what());
      }
    };
    parsed("retime", opt.retime, parse_retime_direction);
    parsed("audio", opt.audio, parse_audio_choice);
    parsed("method", opt.method, parse_blend_method);
    parsed("colour", opt.colour, parse_colour_mode);
    parsed("membrane", opt.membrane, parse_membrane_kind);
    integer(o, "core_rings", where, 0, 20, opt.core_rings);
    integer(o, "crf", where, 0, 50, opt.crf);  // x264enc's quantizer range
    integer(o, "quality_stride", where, 0, 1000, opt.quality_stride);
    if (o.contains("quality")) {
      if (o.at("quality").is_boolean()) opt.quality = o.at("quality").get<bool>();
      else problem(where, "'quality' must be true or false");
    }
    if (str(o, "model", where, s)) {
      opt.model = s.empty() ? "" : absolute(s);
      if (!opt.model.empty() && !fs::is_regular_file(opt.model))
        problem(where, "model " + opt.model + " does not exist");
    }
  }

  void keys(const json& o, const std::string& where, const std::set<std::string>& allowed) {
    for (auto it = o.begin(); it != o.end(); ++it)
      if (!allowed.count(it.key())) problem(where, "unknown key '" + it.key() + "'");
  }

 private:
  std::string path_;
  fs::path base_;
  std::vector<std::string> problems_;
};

const std::set<std::string> kOptionKeys{"mask",       "retime", "audio", "method",        "colour",
                                        "membrane",   "core_rings", "crf", "model", "quality_stride", "quality"};

}  // namespace

Manifest load_manifest(const std::string& path_in) {
  Manifest m;
  m.path = fs::absolute(path_in).lexically_normal().string();
  const json doc = read_document(m.path);
  const fs::path base = fs::path(m.path).parent_path();
  Checker c(m.path, base);
  if (!doc.is_object()) throw Error(m.path, "the manifest is not a table of keys");
  c.keys(doc, "", {"work", "defaults", "shot"});
  std::string work;
  m.work_dir = c.str(doc, "work", "", work) ? c.absolute(work)
                                           : (base / (fs::path(m.path).stem().string() + ".batch")).string();
  ShotOptions defaults;
  if (doc.contains("defaults")) {
    if (!doc.at("defaults").is_object()) {
      c.problem("defaults", "must be a table");
    } else {
      c.keys(doc.at("defaults"), "defaults", kOptionKeys);
      c.options(doc.at("defaults"), "defaults", defaults);
    }
  }
  if (!doc.contains("shot") || !doc.at("shot").is_array() || doc.at("shot").empty()) {
    c.problem("", "no shots (give one or more [[shot]] tables with id, source, target and output)");
    c.fail();
  }
  std::set<std::string> ids;
  std::set<std::string> shot_keys = kOptionKeys;
  shot_keys.insert({"id", "source", "target", "output"});
  const json& shots = doc.at("shot");
  for (size_t i = 0; i < shots.size(); ++i) {
    const json& o = shots[i];
    std::string where = "shot " + std::to_string(i + 1);
    if (!o.is_object()) {
      c.problem(where, "must be a table");
      continue;
    }
    Shot s;
    s.index = i;
    if (!c.str(o, "id", where, s.id)) {
      c.problem(where, "no 'id'");
    } else if (!safe_id(s.id)) {
      c.problem(where, "id '" + s.id + "' must be 1-128 of [A-Za-z0-9._-], not starting with '.'");
    } else {
      where = "shot '" + s.id + "'";
      if (!ids.insert(s.id).second) c.problem(where, "the id is used by an earlier shot");
    }
    c.keys(o, where, shot_keys);
    s.options = defaults;
    c.options(o, where, s.options);
    std::string v;
    if (!c.str(o, "source", where, v)) {
      c.problem(where, "no 'source'");
    } else {
      s.source = c.absolute(v);
      if (!fs::exists(s.source)) c.problem(where, "source " + s.source + " does not exist");
      else if (!fs::is_regular_file(s.source)) c.problem(where, "source " + s.source + " is not a file");
    }
    if (!c.str(o, "target", where, v)) {
      c.problem(where, "no 'target'");
    } else {
      s.target = c.absolute(v);
      if (!fs::exists(s.target)) {
        c.problem(where, "target " + s.target + " does not exist");
      } else if (fs::is_directory(s.target)) {
        if (!fs::is_regular_file(fs::path(s.target) / "target.json"))
          c.problem(where, "target " + s.target + " is a folder but not a prepared target (no target.json)");
      } else {
        s.target_is_video = true;
      }
    }
    if (!c.str(o, "output", where, v)) c.problem(where, "no 'output'");
    else s.output = c.absolute(v);
    m.shots.push_back(std::move(s));
  }
  // Outputs: distinct, and none of them an input of any shot (or the batch's own files).
  std::vector<std::string> inputs{m.path, m.work_dir, m.results_path()};
  for (const Shot& s : m.shots) {
    inputs.push_back(s.source);
    if (s.options.painted_mask()) inputs.push_back(s.options.mask);
    if (!s.options.model.empty()) inputs.push_back(s.options.model);
    if (s.target.empty()) continue;
    try {
      for (const auto& t : target_inputs(s.target)) inputs.push_back(t);
    } catch (const Error& e) {
      c.problem("shot '" + s.id + "'", std::string("target: ") + e.what());
    }
  }
  for (size_t i = 0; i < m.shots.size(); ++i) {
    const Shot& s = m.shots[i];
    if (s.output.empty()) continue;
    const std::string where = "shot '" + s.id + "'";
    if (fs::is_directory(s.output)) c.problem(where, "output " + s.output + " is a folder");
    for (size_t j = 0; j < i; ++j)
      if (same_file(s.output, m.shots[j].output))
        c.problem(where, "output " + s.output + " is also the output of shot '" + m.shots[j].id + "'");
    try {
      refuse_overwrite(s.output, inputs);
    } catch (const Error& e) {
      c.problem(where, e.what());
    }
  }
  if (!c.ok()) c.fail();
  return m;
}

}  // namespace facebooth::batch
