// faceboothd config: TOML (toml++) -> Config, every key checked (config.h).
#include "firmware-app/daemon/config.h"

#include <arpa/inet.h>
#include <netinet/in.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <toml++/toml.h>

#include "pipeline/common/error.h"
#include "pipeline/common/same_file.h"
#include "pipeline/track/track.h"

namespace facebooth::daemon {

namespace {

namespace fs = std::filesystem;

// The schema: table -> keys. Anything else in the file is an error.
const std::map<std::string, std::set<std::string>>& schema() {
  static const std::map<std::string, std::set<std::string>> s = {
      {"camera", {"spec", "timeout_s"}},
      {"trigger", {"spec"}},
      {"led", {"spec"}},
      {"targets", {"folders", "active"}},
      {"take", {"length_s", "track_queue_frames"}},
      {"paths", {"output", "state", "model", "predictor"}},
      {"replay", {"mask", "retime", "audio", "method", "colour", "membrane", "parse", "core_rings", "crf", "stream"}},
      {"audio", {"capture"}},
      {"status", {"listen"}},
      {"privacy", {"keep_takes_h", "keep_results_h", "purge_every_min"}},
      {"share", {"listen", "url", "expires_min", "max_downloads"}},
  };
  return s;
}

class Reader {
 public:
  Reader(const toml::table& root, std::string file) : root_(root), file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string& key, const std::string& problem, const toml::node* n = nullptr) const {
    const int line = n ? static_cast<int>(n->source().begin.line) : 0;
    throw Error(file_ + ":" + std::to_string(line), key + ": " + problem);
  }

  const toml::node* node(const std::string& table, const std::string& key) const {
    const toml::table* t = root_[table].as_table();
    return t ? t->get(key) : nullptr;
  }

  void string(const std::string& table, const std::string& key, std::string& out, bool required = false) const {
    const toml::node* n = node(table, key);
    if (!n) {
      if (required) fail(table + "." + key, "missing (required)");
      return;
    }
    const auto v = n->value<std::string>();
    if (!n->is_string() || !v) fail(table + "." + key, "must be a string", n);
    // TOML may escape any character: a NUL would cut a path short of what
    // was checked, a newline would break the one-line messages.
    for (const char ch : *v) {
      if (static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f) fail(table + "." + key, "contains a control character", n);
    }
    out = *v;
  }

  void number(const std::string& table, const std::string& key, double& out, double lo, double hi) const {
    const toml::node* n = node(table, key);
    if (!n) return;
    if (!n->is_number()) fail(table + "." + key, "must be a number", n);
    const double v = n->value<double>().value_or(NAN);
    if (!(v >= lo && v <= hi)) {
      std::ostringstream m;
      m << v << " is out of range [" << lo << ", " << hi << "]";
      fail(table + "." + key, m.str(), n);
    }
    out = v;
  }

  void integer(const std::string& table, const std::string& key, int& out, int lo, int hi) const {
    const toml::node* n = node(table, key);
    if (!n) return;
    if (!n->is_integer()) fail(table + "." + key, "must be an integer", n);
    const int64_t v = n->value<int64_t>().value_or(0);
    if (v < lo || v > hi) {
      fail(table + "." + key, std::to_string(v) + " is out of range [" + std::to_string(lo) + ", " +
                                  std::to_string(hi) + "]", n);
    }
    out = static_cast<int>(v);
  }

  // A string the pipeline parses (parse_audio_choice, ...): its Error becomes ours.
  template <typename T, typename Parse>
  void choice(const std::string& table, const std::string& key, T& out, Parse parse) const {
    std::string s;
    string(table, key, s);
    if (s.empty() && !node(table, key)) return;
    try {
      out = parse(s);
    } catch (const std::exception& e) {
      fail(table + "." + key, "'" + s + "' is not valid (" + e.what() + ")", node(table, key));
    }
  }

  void check_unknown() const {
    for (const auto& [k, v] : root_) {
      const std::string name(k.str());
      const auto it = schema().find(name);
      if (it == schema().end())
        fail(name, "unknown table (known: camera, trigger, led, targets, take, paths, replay, audio, status, privacy, share)", &v);
      const toml::table* t = v.as_table();
      if (!t) fail(name, "must be a table ([" + name + "])", &v);
      for (const auto& [kk, vv] : *t) {
        if (!it->second.count(std::string(kk.str()))) {
          std::string known;
          for (const auto& s : it->second) known += (known.empty() ? "" : ", ") + s;
          fail(name + "." + std::string(kk.str()), "unknown key (known in [" + name + "]: " + known + ")", &vv);
        }
      }
    }
  }

 private:
  const toml::table& root_;
  std::string file_;
};

bool has_scheme(const std::string& s, const std::string& scheme) { return s.rfind(scheme, 0) == 0; }

}  // namespace

StatusEndpoint parse_status_endpoint(const std::string& text, const std::string& where) {
  StatusEndpoint e;
  if (text.empty() || text == "none") return e;
  if (has_scheme(text, "unix:")) {
    e.kind = StatusEndpoint::Kind::Unix;
    e.path = text.substr(5);
    if (e.path.empty() || e.path[0] != '/') throw Error(where, "'" + text + "': unix: needs an absolute socket path");
    if (e.path.size() > 107) throw Error(where, "'" + text + "': socket path longer than 107 bytes");
    return e;
  }
  const size_t colon = text.rfind(':');
  if (colon == std::string::npos) throw Error(where, "'" + text + "' is neither <host>:<port> nor unix:<path>");
  e.kind = StatusEndpoint::Kind::Tcp;
  e.host = text.substr(0, colon);
  if (e.host == "localhost") e.host = "127.0.0.1";
  if (e.host != "127.0.0.1") throw Error(where, "'" + text + "': only the loopback address 127.0.0.1 is served");
  const std::string port = text.substr(colon + 1);
  char* end = nullptr;
  const long p = std::strtol(port.c_str(), &end, 10);
  if (port.empty() || *end != '\0' || p < 1 || p > 65535) throw Error(where, "'" + text + "': port must be 1..65535");
  e.port = static_cast<int>(p);
  return e;
}

Config parse_config(const std::string& text, const std::string& name) {
  toml::table root;
  try {
    root = toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    throw Error(name + ":" + std::to_string(e.source().begin.line), std::string(e.description()));
  }
  const Reader r(root, name);
  r.check_unknown();

  Config c;
  c.file = name;
  r.string("camera", "spec", c.camera, true);
  r.number("camera", "timeout_s", c.camera_timeout_s, 0.1, 60);
  r.string("trigger", "spec", c.trigger, true);
  r.string("led", "spec", c.led);

  if (const toml::node* n = r.node("targets", "folders")) {
    const toml::array* a = n->as_array();
    if (!a || a->empty()) r.fail("targets.folders", "must be a non-empty array of folder paths", n);
    for (const auto& item : *a) {
      const auto s = item.value<std::string>();
      if (!item.is_string() || !s || s->empty()) r.fail("targets.folders", "every entry must be a folder path (string)", &item);
      for (const char ch : *s) {
        if (static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f) r.fail("targets.folders", "contains a control character", &item);
      }
      c.targets.push_back(*s);
    }
  } else {
    r.fail("targets.folders", "missing (required: prepared target folders, see `facebooth prepare`)");
  }
  c.active_target = c.targets.front();
  if (const toml::node* n = r.node("targets", "active")) {
    std::string a;
    r.string("targets", "active", a);
    bool found = false;
    for (const auto& t : c.targets) {
      if (t == a || fs::path(t).filename() == a || fs::path(t).parent_path().filename() == a) {
        c.active_target = t;
        found = true;
      }
    }
    if (!found) r.fail("targets.active", "'" + a + "' is not one of targets.folders (by path or folder name)", n);
  }

  r.number("take", "length_s", c.take_length_s, 0, 600);
  r.integer("take", "track_queue_frames", c.track_queue_frames, 1, 100000);

  r.string("paths", "output", c.output_dir);
  if (const toml::node* n = r.node("paths", "output")) c.output_dir_line = static_cast<int>(n->source().begin.line);
  r.string("paths", "state", c.state_dir);
  r.string("paths", "model", c.model);
  r.string("paths", "predictor", c.predictor);
  for (const auto& [key, v] : {std::pair{"paths.output", &c.output_dir}, std::pair{"paths.state", &c.state_dir}}) {
    if (v->empty()) r.fail(key, "must not be empty", r.node("paths", std::string(key).substr(6)));
  }

  r.string("replay", "mask", c.mask);
  if (c.mask.empty()) r.fail("replay.mask", "must not be empty", r.node("replay", "mask"));
  if (c.mask != "face" && c.mask != "eyes" && c.mask != "eyes-nose" && c.mask != "mouth" &&
      fs::path(c.mask).extension() != ".png") {
    r.fail("replay.mask", "'" + c.mask + "' is none of face, eyes, eyes-nose, mouth or a .png file", r.node("replay", "mask"));
  }
  r.choice("replay", "retime", c.retime, parse_retime_direction);
  r.choice("replay", "audio", c.audio, parse_audio_choice);
  r.choice("replay", "method", c.method, parse_blend_method);
  r.choice("replay", "colour", c.colour, parse_colour_mode);
  r.choice("replay", "membrane", c.membrane, parse_membrane_kind);
  r.choice("replay", "parse", c.parse, [](const std::string& s) {
    if (s != "on" && s != "off") throw Error("expected on or off");
    return s == "on";
  });
  r.choice("replay", "stream", c.stream, [](const std::string& s) {
    if (s != "on" && s != "off") throw Error("expected on or off");
    return s == "on";
  });
  r.integer("replay", "core_rings", c.core_rings, 0, 20);
  r.integer("replay", "crf", c.crf, 0, 50);  // x264enc's quantizer range

  r.string("audio", "capture", c.audio_capture);
  if (!c.audio_capture.empty()) {
    const toml::node* n = r.node("audio", "capture");
    if (has_scheme(c.audio_capture, "alsa:")) {
      if (c.audio_capture.size() == 5) r.fail("audio.capture", "alsa: needs a device (e.g. alsa:hw:1,0 or alsa:default)", n);
    } else if (has_scheme(c.audio_capture, "test:")) {
      char* end = nullptr;
      const double hz = std::strtod(c.audio_capture.c_str() + 5, &end);
      if (*end != '\0' || !(hz > 0 && hz < 20000)) r.fail("audio.capture", "test:<hz> needs a tone frequency in (0, 20000)", n);
    } else {
      r.fail("audio.capture", "'" + c.audio_capture + "' is neither alsa:<device> nor test:<hz>", n);
    }
  }
  if (c.audio == AudioChoice::Source && c.audio_capture.empty()) {
    r.fail("replay.audio", "'source' (dubbing) needs a sound to take: set audio.capture", r.node("replay", "audio"));
  }

  std::string listen;
  r.string("status", "listen", listen);
  try {
    c.status = parse_status_endpoint(listen, "status.listen");
  } catch (const Error& e) {
    r.fail("status.listen", std::string(e.what()).substr(std::string("status.listen: ").size()), r.node("status", "listen"));
  }

  r.number("privacy", "keep_takes_h", c.privacy.keep_takes_h, 0, INFINITY);
  r.number("privacy", "keep_results_h", c.privacy.keep_results_h, 0.0001, INFINITY);
  r.number("privacy", "purge_every_min", c.privacy.purge_every_min, 0.01, 1440);

  std::string share;
  r.string("share", "listen", share);
  if (!share.empty()) {
    const toml::node* n = r.node("share", "listen");
    const size_t colon = share.rfind(':');
    in_addr a{};
    if (colon == std::string::npos || ::inet_pton(AF_INET, share.substr(0, colon).c_str(), &a) != 1)
      r.fail("share.listen", "'" + share + "' is not <IPv4 address>:<port> (e.g. 0.0.0.0:8633)", n);
    const std::string port = share.substr(colon + 1);
    char* end = nullptr;
    const long p = std::strtol(port.c_str(), &end, 10);
    if (port.empty() || *end != '\0' || p < 1 || p > 65535) r.fail("share.listen", "'" + share + "': port must be 1..65535", n);
    if (c.status.kind == StatusEndpoint::Kind::None)
      r.fail("share.listen", "the links are shown on the kiosk page: set status.listen too", n);
    if (c.status.kind == StatusEndpoint::Kind::Tcp && c.status.port == p && (a.s_addr == htonl(INADDR_LOOPBACK) || a.s_addr == 0))
      r.fail("share.listen", "'" + share + "' is the status listener's port", n);
    c.share.enabled = true;
    c.share.host = share.substr(0, colon);
    c.share.port = static_cast<int>(p);
  }
  r.string("share", "url", c.share.url);
  if (!c.share.url.empty()) {
    const toml::node* n = r.node("share", "url");
    const std::string& u = c.share.url;
    if (u.rfind("http://", 0) != 0 && u.rfind("https://", 0) != 0)
      r.fail("share.url", "'" + u + "' must start with http:// or https://", n);
    if (u.find_first_of(" \"'<>\\^`{|}?#") != std::string::npos) r.fail("share.url", "'" + u + "' has a character a link cannot carry", n);
    while (c.share.url.size() > 8 && c.share.url.back() == '/') c.share.url.pop_back();
  }
  r.number("share", "expires_min", c.share.expires_min, 0.05, 1440);
  r.integer("share", "max_downloads", c.share.max_downloads, 1, 1000);
  return c;
}

namespace {

// Absolute and normalised, without a trailing '/' ("/o/" and "/o" are one folder).
std::string folder_path(const std::string& p) {
  std::error_code ec;
  fs::path q = fs::absolute(p, ec).lexically_normal();
  if (q.has_relative_path() && q.filename().empty()) q = q.parent_path();
  return q.string();
}

// `dir` is `folder` or inside it: one of dir's ancestors (itself first),
// resolved, is the same folder (same_file: names, symlinks, inodes).
bool is_or_inside(const std::string& dir, const std::string& folder) {
  if (dir.empty() || folder.empty()) return false;
  const std::string f = folder_path(folder);
  std::error_code ec;
  fs::path p = fs::weakly_canonical(folder_path(dir), ec);
  if (ec) p = folder_path(dir);
  for (;;) {
    if (same_file(folder_path(p.string()), f)) return true;
    if (!p.has_relative_path()) return false;  // the root
    p = p.parent_path();
  }
}

}  // namespace

void check_output_dir(const Config& c) {
  const std::string out = folder_path(c.output_dir);
  const auto refuse = [&](const std::string& problem) {
    throw Error(c.file + ":" + std::to_string(c.output_dir_line),
                "paths.output: '" + c.output_dir + "' " + problem + "; choose another folder");
  };
  const auto is_or_in = [&](const std::string& folder) {
    return std::string(same_file(out, folder_path(folder)) ? "is" : "is inside");
  };
  for (const std::string& t : c.targets) {
    if (is_or_inside(out, t))
      refuse(is_or_in(t) + " the prepared target folder '" + t +
             "' (targets.folders): a result there could replace the target's files");
  }
  const fs::path json = fs::path(c.active_target) / "target.json";
  std::error_code ec;
  if (fs::is_regular_file(json, ec)) {
    std::string clip;
    try {
      clip = Track::load(json.string()).video;
    } catch (const Error&) {
      // Not readable: load_target says so, with its own message.
    }
    const std::string clip_dir = clip.empty() ? "" : fs::path(clip).parent_path().string();
    if (is_or_inside(out, clip_dir))
      refuse(is_or_in(clip_dir) + " the folder of the active target's clip '" + clip +
             "': a result there could replace the clip");
  }
  const std::string takes = (fs::path(c.state_dir) / "takes").string();
  if (same_file(out, folder_path(takes)))
    refuse("is the takes folder '" + takes + "' (paths.state/takes): a result <id>.mp4 would replace the take <id>.mp4");
}

Config load_config(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, fs::exists(path) ? "cannot read the config file" : "config file does not exist");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_config(ss.str(), path);
}

}  // namespace facebooth::daemon
