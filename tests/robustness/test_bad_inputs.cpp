// The bad-input suite: every kind of input facebooth and
// faceboothd read, malformed, fed to the real binaries. Each case must end
// with exit status 1 and exactly one line on stderr that names the file (or
// spec) and says what is wrong -- never a signal, a hang (each run has a
// timeout) or an "internal error" (exit 2) -- and must leave its folder as it
// found it: no output, no temporary. A few inputs are odd but valid (one
// frame, two faces, a face leaving the frame, another rate and size): those
// must succeed, silently, with the output in place (the documented fallback).
// Inputs are generated at test time: the good clips once per build (cached
// under the build's tests/robustness folder), every bad input in its case's
// own folder.
#include <sys/file.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <thread>
#include <vector>

#include "tests/robustness/run_tool.h"

namespace facebooth::test {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string kBin = FACEBOOTH_BIN_DIR;
const std::string kFacebooth = kBin + "/facebooth";
const std::string kDaemon = kBin + "/faceboothd";
constexpr double kTimeout = 60;  // per run; a case that needs more is a hang

// ---------------------------------------------------------------- good inputs

struct Inputs {
  std::string dir;       // folder of the good inputs (read only for the cases)
  std::string good;      // 8 frames 320x320 at 30 fps, one face
  std::string good25;    // 6 frames 256x320 at 25 fps, one face
  std::string one;       // a single frame with a face
  std::string noface;    // 8 frames, no face
  std::string leaving;   // the face slides out of the frame
  std::string twofaces;  // two faces side by side
  std::string prep;      // `facebooth prepare good.mp4`
  std::string wav;       // audio only
  std::string model, predictor, descriptor;
};

void must(const ToolRun& r, const std::string& what) {
  if (r.timed_out || r.signalled || r.exit_code != 0)
    throw std::runtime_error("making the good inputs: " + what + " failed: " + r.err);
}

std::string ffmpeg() {
  for (const char* p : {"/usr/bin/ffmpeg", "/usr/local/bin/ffmpeg"})
    if (fs::exists(p)) return p;
  throw std::runtime_error("ffmpeg not found (scripts/setup installs it)");
}

void make_inputs(const Inputs& in) {
  const std::string fixture = kBin + "/facebooth-fixture";
  must(run_tool({fixture, "motion", "--out", in.good, "--frames", "8", "--width", "320", "--height", "320"}, 120), "good");
  must(run_tool({fixture, "motion", "--out", in.good25, "--frames", "6", "--fps", "25", "--width", "256", "--height",
                 "320", "--seed", "3"},
                120),
       "good25");
  must(run_tool({fixture, "still", "--out", in.one, "--frames", "1", "--width", "320", "--height", "320"}, 120), "one");
  const std::string ff = ffmpeg();
  const std::vector<std::string> q = {ff, "-hide_banner", "-loglevel", "error", "-y"};
  auto with = [&](std::vector<std::string> a) {
    std::vector<std::string> v = q;
    v.insert(v.end(), a.begin(), a.end());
    return v;
  };
  must(run_tool(with({"-f", "lavfi", "-i", "testsrc=size=320x320:rate=30", "-frames:v", "8", "-pix_fmt", "yuv420p",
                      in.noface}),
                120),
       "noface");
  must(run_tool(with({"-i", in.good, "-vf", "pad=640:320:0:0,crop=320:320:'min(n*64,320)':0", "-pix_fmt", "yuv420p",
                      in.leaving}),
                120),
       "leaving");
  must(run_tool(with({"-i", in.good, "-i", in.good, "-filter_complex", "hstack", "-pix_fmt", "yuv420p", in.twofaces}),
                120),
       "twofaces");
  must(run_tool(with({"-f", "lavfi", "-i", "sine=frequency=440:duration=0.5", in.wav}), 120), "wav");
  must(run_tool({kFacebooth, "prepare", in.good, "-o", in.prep, "-q"}, 120), "prepare");
}

const Inputs& inputs() {
  static const Inputs in = [] {
    Inputs i;
    i.dir = kBin + "/../tests/robustness/inputs";
    fs::create_directories(i.dir);
    i.good = i.dir + "/good.mp4";
    i.good25 = i.dir + "/good25.mp4";
    i.one = i.dir + "/one.mp4";
    i.noface = i.dir + "/noface.mp4";
    i.leaving = i.dir + "/leaving.mp4";
    i.twofaces = i.dir + "/twofaces.mp4";
    i.prep = i.dir + "/prep";
    i.wav = i.dir + "/tone.wav";
    const char* data = std::getenv("FACEBOOTH_DATA_DIR");
    const std::string share = data && *data ? data : kBin + "/../share/facebooth";
    i.model = share + "/default.fbm";
    i.descriptor = share + "/face_descriptor.dat";
    i.predictor = FACEBOOTH_DLIB_LANDMARKS;
    // Once per build, whichever test process comes first (ctest -j runs several).
    const std::string stamp = i.dir + "/.made";
    const int lock = ::open((i.dir + "/.lock").c_str(), O_CREAT | O_RDWR, 0644);
    ::flock(lock, LOCK_EX);
    const bool fresh = fs::exists(stamp) && fs::last_write_time(stamp) > fs::last_write_time(kFacebooth) &&
                       fs::last_write_time(stamp) > fs::last_write_time(i.model);
    if (!fresh) {
      for (const auto& e : fs::directory_iterator(i.dir))
        if (e.path().filename().string()[0] != '.') fs::remove_all(e.path());
      make_inputs(i);
      write_bytes(stamp, "");
    }
    ::flock(lock, LOCK_UN);
    ::close(lock);
    return i;
  }();
  return in;
}

// ---------------------------------------------------------------- the cases

struct Case {
  std::string name;
  std::function<void(const std::string& d)> make;                     // writes the bad input(s) into folder d
  std::function<std::vector<std::string>(const std::string& d)> args;  // the command line
  // Error cases: the file (or spec) the line must name and a piece of the problem.
  std::string names, problem;
  // Valid-but-odd cases (succeeds): exit 0, no stderr, these files made (relative to d).
  bool succeeds = false;
  std::vector<std::string> outputs = {};
  std::map<std::string, std::string> env = {};
  std::string stdout_has = {};  // a documented fallback shows in the output
};

Case ok_case(std::string name, std::function<void(const std::string&)> make,
             std::function<std::vector<std::string>(const std::string&)> args, std::vector<std::string> outputs) {
  Case c{std::move(name), std::move(make), std::move(args), "", ""};
  c.succeeds = true;
  c.outputs = std::move(outputs);
  return c;
}

void nothing(const std::string&) {}

// Bad files every reader meets.
std::string png_bytes() {
  std::vector<uchar> buf;
  cv::imencode(".png", cv::Mat(16, 16, CV_8UC3, cv::Scalar(10, 200, 30)), buf);
  return std::string(buf.begin(), buf.end());
}
const std::string kText = "this is a plain text file, not what its name says\n";

std::string half(const std::string& path) {
  const std::string b = read_bytes(path);
  return b.substr(0, b.size() / 2);
}

std::string random_bytes(size_t n) {
  std::string s(n, '\0');
  uint32_t x = 12345;
  for (auto& c : s) c = static_cast<char>((x = x * 1664525u + 1013904223u) >> 24);
  return s;
}

// The default model with its JSON header changed by `edit` and a valid hash:
// the parser's checks beyond the hash.
std::string model_with(const std::function<void(json&)>& edit) {
  const std::string f = read_bytes(inputs().model);
  uint64_t jsize;
  std::memcpy(&jsize, f.data() + 28, 8);
  json j = json::parse(f.substr(36, jsize));
  edit(j);
  const std::string js = j.dump();
  std::string payload(8, '\0');
  const uint64_t n = js.size();
  std::memcpy(payload.data(), &n, 8);
  payload += js + f.substr(36 + jsize);
  std::string out = f.substr(0, 12);
  const uint64_t size = payload.size(), hash = XXH64(payload.data(), payload.size(), 0);
  out.append(reinterpret_cast<const char*>(&size), 8);
  out.append(reinterpret_cast<const char*>(&hash), 8);
  return out + payload;
}

std::string patched(const std::string& bytes, size_t at, char c) {
  std::string b = bytes;
  b[at] = c;
  return b;
}

// A prepared folder (copy of the good one) whose target.json is edited.
void prep_with(const std::string& d, const std::function<void(json&)>& edit) {
  fs::copy(inputs().prep, d + "/prep", fs::copy_options::recursive);
  json j = json::parse(read_bytes(d + "/prep/target.json"));
  edit(j);
  write_bytes(d + "/prep/target.json", j.dump());
}

std::vector<std::string> replay_into(const std::string& d, const std::string& target) {
  return {kFacebooth, "replay", "--source", inputs().good, "--target", target, "-o", d + "/out.mp4", "-q"};
}
std::vector<std::string> replay_from(const std::string& d, const std::string& source) {
  return {kFacebooth, "replay", "--source", source, "--target", inputs().prep, "-o", d + "/out.mp4", "-q"};
}

std::string keyframes_json(int frame, const std::string& point = "[150.5, 160]", int count = 68) {
  std::string pts;
  for (int i = 0; i < count; ++i) pts += std::string(i ? "," : "") + point;
  return R"({"keyframes": [{"frame": )" + std::to_string(frame) + R"(, "landmarks": [)" + pts + "]}]}";
}

std::vector<std::string> track_with_keys(const std::string& d) {
  return {kFacebooth, "track", inputs().good, "--keyframes", d + "/k.json", "-o", d + "/t.json", "-q"};
}

// A daemon config with one line replaced (key = value under its table).
std::string config(const std::string& d, const std::map<std::string, std::string>& set = {}) {
  std::map<std::string, std::map<std::string, std::string>> t = {
      {"camera", {{"spec", "\"file:" + inputs().good + "?pace=fast\""}}},
      {"trigger", {{"spec", "\"script:" + d + "/events.txt\""}}},
      {"targets", {{"folders", "[\"" + inputs().prep + "\"]"}}},
      {"paths", {{"output", "\"" + d + "/out\""}, {"state", "\"" + d + "/state\""}}},
  };
  for (const auto& [k, v] : set) {
    const size_t dot = k.find('.');
    if (v.empty()) t[k.substr(0, dot)].erase(k.substr(dot + 1));
    else t[k.substr(0, dot)][k.substr(dot + 1)] = v;
  }
  std::string s;
  for (const auto& [table, keys] : t) {
    s += "[" + table + "]\n";
    for (const auto& [k, v] : keys) s += k + " = " + v + "\n";
  }
  return s;
}

// faceboothd --check on a config with `set` applied.
Case check_case(std::string name, std::map<std::string, std::string> set, std::string names_in_spec,
                std::string problem) {
  return Case{std::move(name),
              [set](const std::string& d) {
                write_bytes(d + "/events.txt", "0.5 press\n");
                write_bytes(d + "/c.toml", config(d, set));
              },
              [](const std::string& d) { return std::vector<std::string>{kDaemon, "-c", d + "/c.toml", "--check"}; },
              std::move(names_in_spec), std::move(problem)};
}

// ---------------------------------------------------------------- the runner

struct Outcome {
  ToolRun run;
  std::vector<std::string> before, after;
  std::vector<std::string> args;
  std::string dir;
};

std::string substitute(const std::string& s, const std::string& d) {
  std::string out = s;
  for (size_t at; (at = out.find("{d}")) != std::string::npos;) out.replace(at, 3, d);
  return out;
}

// Runs the cases two at a time (CI has two cores), then checks each.
void run_cases(const std::string& group, const std::vector<Case>& cases) {
  const Inputs& in = inputs();
  const std::vector<std::string> inputs_before = list_tree(in.dir);
  const fs::path root = fs::temp_directory_path() / ("facebooth-bad-inputs-" + std::to_string(::getpid())) / group;
  fs::remove_all(root);
  std::vector<Outcome> out(cases.size());
  std::atomic<size_t> next{0};
  std::mutex error_mu;
  std::string setup_error;
  auto worker = [&] {
    for (size_t i; (i = next++) < cases.size();) {
      Outcome& o = out[i];
      o.dir = (root / ("case-" + std::to_string(i))).string();
      try {
        fs::create_directories(o.dir);
        cases[i].make(o.dir);
        o.before = list_tree(o.dir);
        o.args = cases[i].args(o.dir);
        std::map<std::string, std::string> env;
        for (const auto& [k, v] : cases[i].env) env[k] = substitute(v, o.dir);
        o.run = run_tool(o.args, kTimeout, env);
        o.after = list_tree(o.dir);
      } catch (const std::exception& e) {
        std::lock_guard lock(error_mu);
        setup_error += cases[i].name + ": " + e.what() + "; ";
      }
    }
  };
  std::thread a(worker), b(worker);
  a.join();
  b.join();
  REQUIRE(setup_error.empty());

  for (size_t i = 0; i < cases.size(); ++i) {
    const Case& c = cases[i];
    const Outcome& o = out[i];
    std::string cmd;
    for (const auto& s : o.args) cmd += s + " ";
    INFO(group << " case " << i << ": " << c.name << "\n  " << cmd << "\n  exit " << o.run.exit_code << ", "
               << o.run.seconds << " s\n  stderr: " << o.run.err << "  stdout: " << o.run.out.substr(0, 400));
    CHECK_FALSE(o.run.timed_out);
    CHECK_FALSE(o.run.signalled);
    const std::vector<std::string> err = lines_of(o.run.err);
    if (!c.succeeds) {
      CHECK(o.run.exit_code == 1);
      CHECK(err.size() == 1);
      const std::string line = err.empty() ? std::string() : err.back();
      const std::string named = substitute(c.names, o.dir);
      CHECK(line.find(named) != std::string::npos);
      CHECK(line.find(c.problem) != std::string::npos);
      CHECK(line.find("internal error") == std::string::npos);
      // No output, no temporary, nothing half made (an empty folder, e.g. the
      // daemon's state folder made before the target is checked, is no file).
      for (const auto& f : o.after) {
        INFO("left behind: " << f);
        CHECK((std::count(o.before.begin(), o.before.end(), f) == 1 || fs::is_directory(o.dir + "/" + f)));
      }
      for (const auto& f : o.before) CHECK(fs::exists(o.dir + "/" + f));  // and no input lost
    } else {
      CHECK(o.run.exit_code == 0);
      CHECK(err.empty());
      // The outputs are there and not empty; anything else new is inside an output folder.
      for (const auto& f : c.outputs) {
        CHECK(std::count(o.after.begin(), o.after.end(), f) == 1);
        if (fs::is_regular_file(o.dir + "/" + f)) CHECK(fs::file_size(o.dir + "/" + f) > 0);
      }
      for (const auto& f : o.after) {
        const bool known = std::count(o.before.begin(), o.before.end(), f) ||
                           std::any_of(c.outputs.begin(), c.outputs.end(), [&](const std::string& out) {
                             return f == out || f.rfind(out + "/", 0) == 0;
                           });
        INFO("new entry " << f);
        CHECK(known);
        CHECK(f.find(".tmp") == std::string::npos);
      }
    }
    if (!c.stdout_has.empty()) CHECK(o.run.out.find(substitute(c.stdout_has, o.dir)) != std::string::npos);
  }
  CHECK(list_tree(in.dir) == inputs_before);  // nothing beside the inputs either
  fs::remove_all(root);
  WARN("bad-input suite, " << group << ": " << cases.size() << " cases");
}

// ---------------------------------------------------------------- tables

std::vector<Case> video_cases() {
  const Inputs& in = inputs();
  auto probe = [](const std::string& f) {
    return [f](const std::string& d) { return std::vector<std::string>{kFacebooth, "probe", substitute(f, d)}; };
  };
  auto file = [](const std::string& name, std::function<std::string()> bytes) {
    return [name, bytes](const std::string& d) { write_bytes(d + "/" + name, bytes()); };
  };
  return {
      {"probe: missing file", nothing, probe("{d}/missing.mp4"), "{d}/missing.mp4", "does not exist"},
      {"probe: empty file", file("empty.mp4", [] { return std::string(); }), probe("{d}/empty.mp4"), "{d}/empty.mp4",
       "empty file"},
      {"probe: a folder", [](const std::string& d) { fs::create_directories(d + "/clip.mp4"); }, probe("{d}/clip.mp4"),
       "{d}/clip.mp4", "directory"},
      {"probe: text named .mp4", file("text.mp4", [] { return kText; }), probe("{d}/text.mp4"), "{d}/text.mp4",
       "not a video file"},
      {"probe: PNG named .mp4", file("png.mp4", png_bytes), probe("{d}/png.mp4"), "{d}/png.mp4", "not a video file"},
      {"probe: random bytes named .mp4", file("noise.mp4", [] { return random_bytes(20000); }), probe("{d}/noise.mp4"),
       "{d}/noise.mp4", "not a video file"},
      {"probe: MP4 cut in half", file("cut.mp4", [&] { return half(in.good); }), probe("{d}/cut.mp4"), "{d}/cut.mp4",
       "truncated or corrupt"},
      {"probe: MP4 with its header only", file("head.mp4", [&] { return read_bytes(in.good).substr(0, 40); }),
       probe("{d}/head.mp4"), "{d}/head.mp4", "truncated or corrupt"},
      {"probe: audio only (WAV)", nothing, probe(in.wav), in.wav, "no video stream"},
      {"track: MP4 cut in half", file("cut.mp4", [&] { return half(in.good); }),
       [](const std::string& d) {
         return std::vector<std::string>{kFacebooth, "track", d + "/cut.mp4", "-o", d + "/t.json", "-q"};
       },
       "{d}/cut.mp4", "truncated or corrupt"},
      {"track: text named .mp4", file("text.mp4", [] { return kText; }),
       [](const std::string& d) {
         return std::vector<std::string>{kFacebooth, "track", d + "/text.mp4", "-o", d + "/t.json", "-q"};
       },
       "{d}/text.mp4", "not a video file"},
      {"prepare: a clip without a face", nothing,
       [&](const std::string& d) { return std::vector<std::string>{kFacebooth, "prepare", in.noface, "-o", d + "/p", "-q"}; },
       in.noface, "no face"},
      {"prepare: empty file", file("empty.mp4", [] { return std::string(); }),
       [](const std::string& d) {
         return std::vector<std::string>{kFacebooth, "prepare", d + "/empty.mp4", "-o", d + "/p", "-q"};
       },
       "{d}/empty.mp4", "empty file"},
      {"replay: source cut in half", file("cut.mp4", [&] { return half(in.good); }),
       [](const std::string& d) { return replay_from(d, d + "/cut.mp4"); }, "{d}/cut.mp4", "truncated or corrupt"},
      {"replay: source is a PNG", file("face.png", png_bytes),
       [](const std::string& d) { return replay_from(d, d + "/face.png"); }, "{d}/face.png", "not a video file"},
      {"replay: source is audio only", nothing, [&](const std::string& d) { return replay_from(d, in.wav); }, in.wav,
       "no video stream"},
      {"replay: source without a face", nothing, [&](const std::string& d) { return replay_from(d, in.noface); },
       in.noface, "no face"},
      {"replay: target clip without a face", nothing, [&](const std::string& d) { return replay_into(d, in.noface); },
       in.noface, "no face"},
      {"replay: target is an empty file", file("empty.mp4", [] { return std::string(); }),
       [](const std::string& d) { return replay_into(d, d + "/empty.mp4"); }, "{d}/empty.mp4", "empty file"},
      {"replay: source missing", nothing, [](const std::string& d) { return replay_from(d, d + "/gone.mp4"); },
       "{d}/gone.mp4", "does not exist"},
      {"align: source is text", file("text.mp4", [] { return kText; }),
       [&](const std::string& d) {
         return std::vector<std::string>{kFacebooth, "align", "--source", d + "/text.mp4", "--target", in.prep,
                                         "--preview", d + "/p.mp4", "-q"};
       },
       "{d}/text.mp4", "not a video file"},
      {"eval: result is text", file("r.mp4", [] { return kText; }),
       [&](const std::string& d) {
         return std::vector<std::string>{kFacebooth, "eval", d + "/r.mp4", "--target", in.prep, "-q"};
       },
       "{d}/r.mp4", "not a video file"},
  };
}

std::vector<Case> odd_clip_cases() {
  const Inputs& in = inputs();
  return {
      ok_case("replay: a one-frame source", nothing, [&](const std::string& d) { return replay_from(d, in.one); },
              {"out.mp4"}),
      ok_case("replay: a one-frame target", nothing, [&](const std::string& d) { return replay_into(d, in.one); },
              {"out.mp4"}),
      ok_case("replay: two faces in the source (the largest is used)", nothing,
              [&](const std::string& d) { return replay_from(d, in.twofaces); }, {"out.mp4"}),
      ok_case("replay: the source's face leaves the frame", nothing,
              [&](const std::string& d) { return replay_from(d, in.leaving); }, {"out.mp4"}),
      ok_case("replay: source 25 fps 256x320 into target 30 fps 320x320", nothing,
              [&](const std::string& d) { return replay_from(d, in.good25); }, {"out.mp4"}),
      ok_case("prepare: the face leaves the frame", nothing,
              [&](const std::string& d) {
                return std::vector<std::string>{kFacebooth, "prepare", in.leaving, "-o", d + "/p", "-q"};
              },
              {"p", "p/target.json"}),
  };
}

std::vector<Case> prepared_cases() {
  const Inputs& in = inputs();
  auto target = [](const std::string& d) { return replay_into(d, d + "/prep"); };
  auto edit = [](std::function<void(json&)> f) { return [f](const std::string& d) { prep_with(d, f); }; };
  return {
      {"folder without target.json", [](const std::string& d) { fs::create_directories(d + "/prep"); }, target,
       "{d}/prep", "not a prepared target"},
      {"target.json empty",
       [](const std::string& d) {
         fs::copy(inputs().prep, d + "/prep", fs::copy_options::recursive);
         write_bytes(d + "/prep/target.json", "");
       },
       target, "{d}/prep/target.json", "not a track file"},
      {"target.json cut in half",
       [](const std::string& d) {
         fs::copy(inputs().prep, d + "/prep", fs::copy_options::recursive);
         write_bytes(d + "/prep/target.json", half(inputs().prep + "/target.json"));
       },
       target, "{d}/prep/target.json", "not a track file"},
      {"target.json is a PNG",
       [](const std::string& d) {
         fs::copy(inputs().prep, d + "/prep", fs::copy_options::recursive);
         write_bytes(d + "/prep/target.json", png_bytes());
       },
       target, "{d}/prep/target.json", "not a track file"},
      {"another format", edit([](json& j) { j["format"] = "something-else"; }), target, "{d}/prep/target.json",
       "not a facebooth track file"},
      {"newer version", edit([](json& j) { j["version"] = 99; }), target, "{d}/prep/target.json", "newer"},
      {"another model", edit([](json& j) { j["model_hash"] = "0123456789abcdef"; }), target, "{d}/prep/target.json",
       "model"},
      {"its video is gone",
       [](const std::string& d) {
         prep_with(d, [&](json& j) { j["video"] = d + "/gone.mp4"; });
         for (const auto& e : fs::directory_iterator(d + "/prep"))
           if (e.path().extension() == ".mp4") fs::remove(e.path());
       },
       target, "{d}/prep", "missing"},
      {"its video is text",
       [](const std::string& d) {
         write_bytes(d + "/text.mp4", kText);
         prep_with(d, [&](json& j) { j["video"] = d + "/text.mp4"; });
         for (const auto& e : fs::directory_iterator(d + "/prep"))
           if (e.path().extension() == ".mp4") write_bytes(e.path().string(), kText);
       },
       target, "{d}/", "not a video file"},
      {"fewer frames than its video", edit([](json& j) { j["frames"].erase(j["frames"].begin()); }), target,
       "{d}/prep", "frames"},
      {"no frames at all", edit([](json& j) { j["frames"] = json::array(); }), target, "{d}/prep", "frame"},
      {"67 landmarks", edit([](json& j) { j["frames"][0]["landmarks"].erase(j["frames"][0]["landmarks"].begin()); }),
       target, "{d}/prep/target.json", "68"},
      {"rotation of 8 numbers", edit([](json& j) { j["frames"][0]["R"].erase(j["frames"][0]["R"].begin()); }), target,
       "{d}/prep/target.json", "rotation"},
      {"weights of the wrong size", edit([](json& j) { j["frames"][0]["expr"].push_back(0.5); }), target,
       "{d}/prep/target.json", "weights"},
      {"identity of the wrong size", edit([](json& j) { j["identity"] = json::array({1.0}); }), target,
       "{d}/prep/target.json", "identity"},
      {"a frame missing its pose", edit([](json& j) { j["frames"][1].erase("s"); }), target, "{d}/prep/target.json",
       "malformed track file"},
      {"a number that is a string", edit([](json& j) { j["frames"][1]["s"] = "big"; }), target,
       "{d}/prep/target.json", "not a number"},
      {"negative frame size", edit([](json& j) { j["width"] = -320; }), target, "{d}/prep/target.json", "width"},
      {"absurd frame size", edit([](json& j) { j["height"] = 2000000000; }), target, "{d}/prep/target.json", "height"},
      {"fps out of range", edit([](json& j) { j["fps"] = -30; }), target, "{d}/prep/target.json", "fps"},
      {"huge pose numbers (1e999 reads as infinity)",
       [](const std::string& d) {
         prep_with(d, [](json& j) { j["frames"][2]["s"] = 12345.5; });
         std::string t = read_bytes(d + "/prep/target.json");
         t.replace(t.find("12345.5"), 7, "1e999");
         write_bytes(d + "/prep/target.json", t);
       },
       target, "{d}/prep/target.json", "number"},
      {"huge integer frame size",
       [](const std::string& d) {
         prep_with(d, [](json& j) { j["width"] = 12345; });
         std::string t = read_bytes(d + "/prep/target.json");
         t.replace(t.find("\"width\":12345"), 13, "\"width\":1e300");
         write_bytes(d + "/prep/target.json", t);
       },
       target, "{d}/prep/target.json", "width"},
      {"target is a folder of something else",
       [](const std::string& d) { write_bytes(d + "/prep/notes.txt", kText); }, target, "{d}/prep",
       "not a prepared target"},
      {"prepare into a folder path that is a file", [](const std::string& d) { write_bytes(d + "/p", kText); },
       [&](const std::string& d) { return std::vector<std::string>{kFacebooth, "prepare", in.good, "-o", d + "/p", "-q"}; },
       "{d}/p", ""},
  };
}

std::vector<Case> mask_and_keyframe_cases() {
  const Inputs& in = inputs();
  auto with_mask = [&](const std::string& mask) {
    return [&in, mask](const std::string& d) {
      return std::vector<std::string>{kFacebooth, "replay", "--source", in.good, "--target", in.prep,
                                      "-o", d + "/out.mp4", "--mask", substitute(mask, d), "-q"};
    };
  };
  auto keys = [](std::string text) { return [text](const std::string& d) { write_bytes(d + "/k.json", text); }; };
  return {
      {"mask: missing PNG", nothing, with_mask("{d}/mask.png"), "{d}/mask.png", "does not exist"},
      {"mask: empty PNG", [](const std::string& d) { write_bytes(d + "/mask.png", ""); }, with_mask("{d}/mask.png"),
       "{d}/mask.png", "cannot read"},
      {"mask: text named .png", [](const std::string& d) { write_bytes(d + "/mask.png", kText); },
       with_mask("{d}/mask.png"), "{d}/mask.png", "cannot read"},
      {"mask: PNG cut in half",
       [](const std::string& d) {
         std::vector<uchar> buf;
         cv::Mat m(320, 320, CV_8UC1, cv::Scalar(0));
         cv::randu(m, 0, 255);
         cv::imencode(".png", m, buf);
         write_bytes(d + "/mask.png", std::string(buf.begin(), buf.begin() + static_cast<long>(buf.size() / 2)));
       },
       with_mask("{d}/mask.png"), "{d}/mask.png", "cannot read"},
      {"mask: wrong size", [](const std::string& d) { write_bytes(d + "/mask.png", png_bytes()); },
       with_mask("{d}/mask.png"), "{d}/mask.png", "16x16"},
      {"mask: nothing painted",
       [](const std::string& d) { cv::imwrite(d + "/mask.png", cv::Mat(320, 320, CV_8UC1, cv::Scalar(0))); },
       with_mask("{d}/mask.png"), "{d}/mask.png", "covers none"},
      {"mask: unknown region name", nothing, with_mask("forehead"), "forehead", "region"},
      {"keyframes: missing", nothing, track_with_keys, "{d}/k.json", "cannot open"},
      {"keyframes: empty", keys(""), track_with_keys, "{d}/k.json", "not a key-frame file"},
      {"keyframes: PNG", [](const std::string& d) { write_bytes(d + "/k.json", png_bytes()); }, track_with_keys,
       "{d}/k.json", "not a key-frame file"},
      {"keyframes: an array, not an object", keys("[1, 2, 3]"), track_with_keys, "{d}/k.json", "not a key-frame file"},
      {"keyframes: 67 landmarks", keys(keyframes_json(2, "[150, 160]", 67)), track_with_keys, "{d}/k.json",
       "expected 68"},
      {"keyframes: a landmark that is text", keys(keyframes_json(2, "[\"x\", 160]")), track_with_keys, "{d}/k.json",
       "not a number"},
      {"keyframes: frame past the end", keys(keyframes_json(99)), track_with_keys, "{d}/k.json", "99"},
      {"keyframes: negative frame", keys(keyframes_json(-1)), track_with_keys, "{d}/k.json", "-1"},
      {"keyframes: frame 1e10", keys(R"({"keyframes": [{"frame": 1e10, "landmarks": []}]})"), track_with_keys,
       "{d}/k.json", "frame"},
      {"keyframes: a landmark at infinity (1e999)", keys(keyframes_json(2, "[1e999, 160]")), track_with_keys,
       "{d}/k.json", "number"},
      {"keyframes: a landmark far outside the frame", keys(keyframes_json(2, "[5000, 160]")), track_with_keys,
       "{d}/k.json", "outside"},
  };
}

std::vector<Case> model_and_data_cases() {
  const Inputs& in = inputs();
  auto info = [](const std::string& f) {
    return [f](const std::string& d) { return std::vector<std::string>{kFacebooth, "model", "info", substitute(f, d)}; };
  };
  auto model = [](std::function<std::string()> bytes) {
    return [bytes](const std::string& d) { write_bytes(d + "/m.fbm", bytes()); };
  };
  const std::string m = "{d}/m.fbm";
  auto tfjs = [](std::string manifest, std::string shard) {
    return [manifest, shard](const std::string& d) {
      write_bytes(d + "/tf/face_recognition_model-weights_manifest.json", manifest);
      write_bytes(d + "/tf/face_recognition_model.bin", shard);
    };
  };
  auto descriptor = [](const std::string& d) {
    return std::vector<std::string>{kFacebooth, "model", "descriptor", "--tfjs", d + "/tf", "-o", d + "/fd.dat"};
  };
  const std::string manifest = "{d}/tf/face_recognition_model-weights_manifest.json";
  return {
      {"model: missing", nothing, info(m), m, "does not exist"},
      {"model: empty", model([] { return std::string(); }), info(m), m, "empty model file"},
      {"model: a PNG", model(png_bytes), info(m), m, "not a facebooth model file"},
      {"model: text", model([] { return kText; }), info(m), m, "not a facebooth model file"},
      {"model: a folder", [](const std::string& d) { fs::create_directories(d + "/m.fbm"); }, info(m), m, "directory"},
      {"model: cut in half", model([&] { return half(in.model); }), info(m), m, "truncated model file"},
      {"model: version 2", model([&] { return patched(read_bytes(in.model), 8, 2); }), info(m), m, "newer"},
      {"model: version 0", model([&] { return patched(read_bytes(in.model), 8, 0); }), info(m), m,
       "unsupported model file version 0"},
      {"model: one byte changed", model([&] {
         const std::string b = read_bytes(in.model);
         return patched(b, b.size() - 5, static_cast<char>(b[b.size() - 5] ^ 0x55));
       }),
       info(m), m, "content hash mismatch"},
      {"model: absurd ranks", model([] { return model_with([](json& j) { j["ranks"] = {100000, 100000, 100000}; }); }),
       info(m), m, "rank"},
      {"model: negative vertex count", model([] { return model_with([](json& j) { j["vertex_count"] = -5; }); }),
       info(m), m, "vertex"},
      {"model: landmark past the mesh",
       model([] { return model_with([](json& j) { j["landmarks"][3] = 1000000; }); }), info(m), m, "landmark"},
      {"model: region vertex past the mesh",
       model([] { return model_with([](json& j) { j["regions"]["mouth"].push_back(-7); }); }), info(m), m,
       "region"},
      {"model: huge triangle count", model([] { return model_with([](json& j) { j["triangles"] = 1e15; }); }),
       info(m), m, "triangle"},
      {"model: a PNG, to replay", model(png_bytes),
       [&](const std::string& d) {
         return std::vector<std::string>{kFacebooth, "replay", "--source", in.good, "--target", in.prep,
                                         "-o", d + "/out.mp4", "--model", d + "/m.fbm", "-q"};
       },
       m, "not a facebooth model file"},
      {"predictor: missing", nothing,
       [&](const std::string& d) {
         return std::vector<std::string>{kFacebooth, "track", in.good, "-o", d + "/t.json", "--landmarks",
                                         d + "/sp.dat", "-q"};
       },
       "{d}/sp.dat", "not found"},
      {"predictor: a PNG", [](const std::string& d) { write_bytes(d + "/sp.dat", png_bytes()); },
       [&](const std::string& d) {
         return std::vector<std::string>{kFacebooth, "track", in.good, "-o", d + "/t.json", "--landmarks",
                                         d + "/sp.dat", "-q"};
       },
       "{d}/sp.dat", "not a dlib shape predictor"},
      {"predictor: a face model", nothing,
       [&](const std::string& d) {
         return std::vector<std::string>{kFacebooth, "track", in.good, "-o", d + "/t.json", "--landmarks", in.model,
                                         "-q"};
       },
       in.model, "not a dlib shape predictor"},
      {"TF.js manifest: folder missing", nothing, descriptor, manifest, "cannot open"},
      {"TF.js manifest: text", tfjs(kText, ""), descriptor, manifest, "not a TF.js weights manifest"},
      {"TF.js manifest: an object, not groups", tfjs("{}", ""), descriptor, manifest, "not a TF.js weights manifest"},
      {"TF.js manifest: shard shorter than the tensors",
       tfjs(R"([{"paths":["face_recognition_model.bin"],"weights":[{"name":"fc","shape":[256,128],"dtype":"float32"}]}])",
            std::string(100, 'x')),
       descriptor, "{d}/tf/face_recognition_model.bin", "shorter than the manifest"},
      {"TF.js manifest: absurd shape",
       tfjs(R"([{"paths":["face_recognition_model.bin"],"weights":[{"name":"fc","shape":[2097152,2097152,2097152,4],"dtype":"float32"}]}])",
            std::string(100, 'x')),
       descriptor, manifest, "shape"},
      {"TF.js manifest: negative shape",
       tfjs(R"([{"paths":["face_recognition_model.bin"],"weights":[{"name":"fc","shape":[-1,4],"dtype":"float32"}]}])",
            std::string(100, 'x')),
       descriptor, manifest, "shape"},
      {"TF.js manifest: shard path leaves the folder",
       tfjs(R"([{"paths":["../../../../etc/passwd"],"weights":[{"name":"fc","shape":[4],"dtype":"float32"}]}])", ""),
       descriptor, manifest, "../../../../etc/passwd"},
      {"TF.js manifest: well formed, wrong network",
       tfjs(R"([{"paths":["face_recognition_model.bin"],"weights":[{"name":"fc","shape":[4],"dtype":"float32"}]}])",
            std::string(16, '\0')),
       descriptor, "{d}/tf", ""},
  };
}

std::vector<Case> descriptor_fallback_cases() {
  // The face descriptor network only feeds eval's identity figures: a bad one
  // is a documented fallback ("identity: unavailable (<file>: <problem>)").
  const Inputs& in = inputs();
  auto eval = [&](const std::string&) {
    return std::vector<std::string>{kFacebooth, "eval",   in.good, "--target", in.prep,
                                    "--source",  in.good, "--stride", "4",   "-q"};
  };
  auto with = [](std::function<std::string()> bytes) {
    return [bytes](const std::string& d) { write_bytes(d + "/share/face_descriptor.dat", bytes()); };
  };
  std::vector<Case> out;
  for (const auto& [name, bytes] : std::vector<std::pair<std::string, std::function<std::string()>>>{
           {"descriptor: a PNG", png_bytes},
           {"descriptor: cut in half", [&] { return half(in.descriptor); }},
           {"descriptor: the shape predictor's first MB",
            [&] { return read_bytes(in.predictor).substr(0, 1 << 20); }}}) {
    Case c = ok_case(name, with(bytes), eval, {});
    c.env = {{"FACEBOOTH_DATA_DIR", "{d}/share"}, {"FACEBOOTH_MODEL", in.model}};
    c.stdout_has = "identity: unavailable ({d}/share/face_descriptor.dat: ";
    out.push_back(c);
  }
  return out;
}

std::vector<Case> daemon_cases() {
  auto start = [](const std::string& d) { return std::vector<std::string>{kDaemon, "-c", d + "/c.toml"}; };
  const std::string c = "{d}/c.toml";
  auto raw = [](std::string text) {
    return [text](const std::string& d) { write_bytes(d + "/c.toml", substitute(text, d)); };
  };
  auto chk = [](const std::string& d) { return std::vector<std::string>{kDaemon, "-c", d + "/c.toml", "--check"}; };
  return {
      {"config: missing", nothing, chk, c, "does not exist"},
      {"config: empty", raw(""), chk, c, "camera.spec"},
      {"config: a folder", [](const std::string& d) { fs::create_directories(d + "/c.toml"); }, chk, c, "c.toml"},
      {"config: a PNG", [](const std::string& d) { write_bytes(d + "/c.toml", png_bytes()); }, chk, c, ""},
      {"config: not TOML", raw("camera = [unclosed\n"), chk, c, ""},
      check_case("config: unknown key", {{"take.lenght_s", "4"}}, c, "unknown key"),
      check_case("config: unknown table", {{"cameras.spec", "\"x\""}}, c, "unknown table"),
      check_case("config: crf is text", {{"replay.crf", "\"high\""}}, c, "must be an integer"),
      check_case("config: crf past 64 bits", {{"replay.crf", "99999999999999999999"}}, c, ""),
      check_case("config: take length nan", {{"take.length_s", "nan"}}, c, "out of range"),
      check_case("config: take length inf", {{"take.length_s", "inf"}}, c, "out of range"),
      check_case("config: take length 1e400", {{"take.length_s", "1e400"}}, c, ""),
      check_case("config: negative queue", {{"take.track_queue_frames", "-1"}}, c, "out of range"),
      check_case("config: no target folders", {{"targets.folders", "[]"}}, c, "targets.folders"),
      check_case("config: no camera", {{"camera.spec", ""}}, c, "camera.spec"),
      check_case("config: status on every interface", {{"status.listen", "\"0.0.0.0:8631\""}}, c, "loopback"),
      check_case("config: status port 99999", {{"status.listen", "\"127.0.0.1:99999\""}}, c, "port"),
      check_case("config: unknown mask", {{"replay.mask", "\"blob\""}}, c, "replay.mask"),
      check_case("config: unknown audio capture", {{"audio.capture", "\"pulse:x\""}}, c, "audio.capture"),
      check_case("spec: unknown camera kind", {{"camera.spec", "\"usb:0\""}}, c, "unknown camera kind"),
      check_case("spec: v4l2 width is text", {{"camera.spec", "\"v4l2:/dev/video0?width=abc\""}}, c, "width"),
      check_case("spec: v4l2 width past 32 bits", {{"camera.spec", "\"v4l2:/dev/video0?width=99999999999\""}}, c,
                 "width"),
      check_case("spec: v4l2 unknown option", {{"camera.spec", "\"v4l2:/dev/video0?colour=1\""}}, c, "unknown option"),
      check_case("spec: v4l2 without device", {{"camera.spec", "\"v4l2:?width=640\""}}, c, "no device"),
      check_case("spec: fake camera fps nan", {{"camera.spec", "\"file:x.mp4?fps=nan\""}}, c, "fps"),
      check_case("spec: fake camera stall without seconds", {{"camera.spec", "\"file:x.mp4?stall=3\""}}, c, "stall"),
      check_case("spec: libcamera height 0", {{"camera.spec", "\"libcamera:?height=0\""}}, c, "height"),
      check_case("spec: gpio trigger without a line", {{"trigger.spec", "\"gpio:gpiochip0\""}}, c, "gpio:"),
      check_case("spec: gpio trigger negative debounce", {{"trigger.spec", "\"gpio:gpiochip0:17?debounce_ms=-5\""}}, c,
                 "debounce_ms"),
      check_case("spec: gpio bias unknown", {{"trigger.spec", "\"gpio:gpiochip0:17?bias=strong\""}}, c, "bias"),
      check_case("spec: unknown trigger kind", {{"trigger.spec", "\"button:1\""}}, c, "unknown trigger kind"),
      check_case("spec: socket trigger without a path", {{"trigger.spec", "\"socket:\""}}, c, "no path"),
      check_case("spec: trigger script missing", {{"trigger.spec", "\"script:/nonexistent/events.txt\""}},
                 "/nonexistent/events.txt", "cannot open"),
      {"spec: trigger script with a bad line",
       [](const std::string& d) {
         write_bytes(d + "/events.txt", "0.5 press\nsoon release\n");
         write_bytes(d + "/c.toml", config(d));
       },
       chk, "{d}/events.txt:2", "not a number"},
      check_case("spec: LED blinking too fast", {{"led.spec", "\"gpio:gpiochip0:18?blink_ms=5\""}}, c, "blink_ms"),
      check_case("spec: LED line is text", {{"led.spec", "\"gpio:gpiochip0:x\""}}, c, "offset"),
      {"daemon: model file is a PNG",
       [](const std::string& d) {
         write_bytes(d + "/m.fbm", png_bytes());
         write_bytes(d + "/events.txt", "0.5 press\n");
         write_bytes(d + "/c.toml", config(d, {{"paths.model", "\"" + d + "/m.fbm\""}}));
       },
       start, "{d}/m.fbm", "not a facebooth model file"},
      {"daemon: predictor is text",
       [](const std::string& d) {
         write_bytes(d + "/sp.dat", kText);
         write_bytes(d + "/events.txt", "0.5 press\n");
         write_bytes(d + "/c.toml", config(d, {{"paths.predictor", "\"" + d + "/sp.dat\""}}));
       },
       start, "{d}/sp.dat", "not a dlib shape predictor"},
      {"daemon: target's track file is text",
       [&](const std::string& d) {
         fs::copy(inputs().prep, d + "/t", fs::copy_options::recursive);
         write_bytes(d + "/t/target.json", kText);
         write_bytes(d + "/events.txt", "0.5 press\n");
         write_bytes(d + "/c.toml", config(d, {{"targets.folders", "[\"" + d + "/t\"]"}}));
       },
       start, "{d}/t/target.json", "not a track file"},
      {"daemon: target folder not prepared",
       [&](const std::string& d) {
         fs::create_directories(d + "/t");
         write_bytes(d + "/events.txt", "0.5 press\n");
         write_bytes(d + "/c.toml", config(d, {{"targets.folders", "[\"" + d + "/t\"]"}}));
       },
       start, "{d}/t", "not a prepared target"},
  };
}

}  // namespace

TEST_CASE("bad inputs: videos", "[robustness]") { run_cases("videos", video_cases()); }
TEST_CASE("bad inputs: odd but valid clips succeed", "[robustness]") { run_cases("odd-clips", odd_clip_cases()); }
TEST_CASE("bad inputs: prepared targets and track files", "[robustness]") {
  run_cases("prepared", prepared_cases());
}
TEST_CASE("bad inputs: painted masks and key frames", "[robustness]") {
  run_cases("masks-keyframes", mask_and_keyframe_cases());
}
TEST_CASE("bad inputs: models, predictor, TF.js weights", "[robustness]") {
  run_cases("models", model_and_data_cases());
}
TEST_CASE("bad inputs: a bad face descriptor network is eval's documented fallback", "[robustness]") {
  run_cases("descriptor", descriptor_fallback_cases());
}
TEST_CASE("bad inputs: daemon config and device specs", "[robustness]") { run_cases("daemon", daemon_cases()); }

TEST_CASE("bad inputs: how many", "[robustness]") {
  const size_t n = video_cases().size() + odd_clip_cases().size() + prepared_cases().size() +
                   mask_and_keyframe_cases().size() + model_and_data_cases().size() +
                   descriptor_fallback_cases().size() + daemon_cases().size();
  WARN("bad-input suite: " << n << " cases in all");
  CHECK(n >= 100);
}

}  // namespace facebooth::test
