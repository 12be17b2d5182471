// faceboothd config, job records and the status server, without a camera.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <set>

#include <nlohmann/json.hpp>

#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/job.h"
#include "firmware-app/daemon/status.h"
#include "firmware-app/daemon/status_server.h"
#include "pipeline/common/error.h"
#include "pipeline/track/track.h"
#include "tests/daemon/daemon_test_util.h"

using namespace facebooth;
using namespace facebooth::daemon;
namespace fs = std::filesystem;

namespace {

const std::string kMinimal = R"(
[camera]
spec = "file:clip.mp4?pace=real"
[trigger]
spec = "script:events.txt"
[targets]
folders = ["/t/a", "/t/kiosk"]
)";

std::string error_of(const std::string& text) {
  try {
    parse_config(text, "booth.toml");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("config: defaults of every optional key", "[daemon][config]") {
  const Config c = parse_config(kMinimal, "booth.toml");
  CHECK(c.camera == "file:clip.mp4?pace=real");
  CHECK(c.trigger == "script:events.txt");
  CHECK(c.led.empty());
  REQUIRE(c.targets.size() == 2);
  CHECK(c.active_target == "/t/a");
  CHECK(c.take_length_s == 0);
  CHECK(c.track_queue_frames == 90);
  CHECK(c.camera_timeout_s == 2);
  CHECK(c.output_dir == "/var/lib/facebooth/output");
  CHECK(c.state_dir == "/var/lib/facebooth");
  CHECK(c.mask == "face");
  CHECK(c.retime == RetimeDirection::SourceToTarget);
  CHECK(c.audio == AudioChoice::Target);
  CHECK(c.method == BlendMethod::Seam);
  CHECK(c.crf == 18);
  CHECK(c.core_rings == 1);
  CHECK(c.membrane == MembraneKind::Ratio);
  CHECK(c.parse);
  CHECK_FALSE(c.stream);  // the whole clip after the take, unless asked
  CHECK(c.audio_capture.empty());
  CHECK(c.status.kind == StatusEndpoint::Kind::None);
}

TEST_CASE("config: every key read", "[daemon][config]") {
  const Config c = parse_config(kMinimal + R"(
[led]
spec = "gpio:gpiochip0:27"
[take]
length_s = 4.5
track_queue_frames = 12
[paths]
output = "/o"
state = "/s"
model = "/m.fbm"
predictor = "/p.dat"
[replay]
mask = "mouth"
retime = "off"
audio = "source"
method = "classic"
membrane = "additive"
parse = "off"
core_rings = 3
crf = 23
stream = "off"
[audio]
capture = "test:440"
[status]
listen = "localhost:8631"
)" + std::string(""), "booth.toml");
  CHECK(c.led == "gpio:gpiochip0:27");
  CHECK(c.take_length_s == 4.5);
  CHECK(c.track_queue_frames == 12);
  CHECK(c.output_dir == "/o");
  CHECK(c.state_dir == "/s");
  CHECK(c.model == "/m.fbm");
  CHECK(c.predictor == "/p.dat");
  CHECK(c.mask == "mouth");
  CHECK(c.retime == RetimeDirection::Off);
  CHECK(c.audio == AudioChoice::Source);
  CHECK(c.method == BlendMethod::Classic);
  CHECK(c.crf == 23);
  CHECK(c.core_rings == 3);
  CHECK(c.membrane == MembraneKind::Additive);
  CHECK_FALSE(c.parse);
  CHECK_FALSE(c.stream);
  CHECK(c.audio_capture == "test:440");
  CHECK(c.status.kind == StatusEndpoint::Kind::Tcp);
  CHECK(c.status.host == "127.0.0.1");
  CHECK(c.status.port == 8631);
}

TEST_CASE("config: active target by folder name", "[daemon][config]") {
  std::string text = kMinimal;
  text.replace(text.find("folders"), 0, "active = \"kiosk\"\n");
  CHECK(parse_config(text, "booth.toml").active_target == "/t/kiosk");
}

TEST_CASE("config: one-line errors name the file, the line and the key", "[daemon][config]") {
  // Each case: the text appended (or the whole file) and what the message must say.
  const std::vector<std::pair<std::string, std::string>> cases = {
      {kMinimal + "[take]\nlength = 3\n", "booth.toml:9: take.length: unknown key"},
      {kMinimal + "[cammera]\nspec = \"x\"\n", "booth.toml:8: cammera: unknown table"},
      {kMinimal + "[take]\nlength_s = -1\n", "booth.toml:9: take.length_s: -1 is out of range"},
      {kMinimal + "[take]\nlength_s = \"ten\"\n", "booth.toml:9: take.length_s: must be a number"},
      {kMinimal + "[take]\ntrack_queue_frames = 1.5\n", "take.track_queue_frames: must be an integer"},
      {kMinimal + "[replay]\naudio = \"both\"\n", "booth.toml:9: replay.audio: 'both' is not valid"},
      {kMinimal + "[replay]\naudio = \"source\"\n", "replay.audio: 'source' (dubbing) needs a sound to take"},
      {kMinimal + "[replay]\nretime = \"sideways\"\n", "replay.retime: 'sideways' is not valid"},
      {kMinimal + "[replay]\nmask = \"nose\"\n", "replay.mask: 'nose' is none of"},
      {kMinimal + "[replay]\ncrf = 99\n", "replay.crf: 99 is out of range [0, 50]"},
      // x264enc takes 0..50: 51 was accepted here and failed only at the first replay.
      {kMinimal + "[replay]\ncrf = 51\n", "replay.crf: 51 is out of range [0, 50]"},
      {kMinimal + "[replay]\ncore_rings = -1\n", "replay.core_rings: -1 is out of range [0, 20]"},
      {kMinimal + "[replay]\nmembrane = \"soft\"\n", "replay.membrane: 'soft' is not valid"},
      {kMinimal + "[replay]\nparse = \"yes\"\n", "replay.parse: 'yes' is not valid (expected on or off)"},
      {kMinimal + "[replay]\nstream = \"live\"\n", "replay.stream: 'live' is not valid (expected on or off)"},
      {kMinimal + "[audio]\ncapture = \"pulse:x\"\n", "audio.capture: 'pulse:x' is neither"},
      {kMinimal + "[audio]\ncapture = \"test:abc\"\n", "audio.capture: test:<hz>"},
      {kMinimal + "[status]\nlisten = \"0.0.0.0:80\"\n", "status.listen: '0.0.0.0:80': only the loopback"},
      {kMinimal + "[status]\nlisten = \"127.0.0.1:0\"\n", "status.listen: '127.0.0.1:0': port must be"},
      {kMinimal + "[status]\nlisten = \"unix:rel.sock\"\n", "needs an absolute socket path"},
      {kMinimal + "[targets2]\n", "targets2: unknown table"},
      {"[trigger]\nspec = \"script:x\"\n[targets]\nfolders=[\"/t\"]\n", "booth.toml:0: camera.spec: missing (required)"},
      {"[camera]\nspec = \"file:x\"\n[trigger]\nspec = \"script:x\"\n", "targets.folders: missing"},
      {"[camera]\nspec = \"file:x\"\n[trigger]\nspec = \"script:x\"\n[targets]\nfolders = []\n",
       "targets.folders: must be a non-empty array"},
      {kMinimal + "[targets]\n", "booth.toml:"},  // a redefined table: toml++'s own parse error
      {"[camera\n", "booth.toml:1: "},
  };
  for (const auto& [text, expected] : cases) {
    const std::string m = error_of(text);
    INFO(text);
    CHECK(m.find(expected) != std::string::npos);
    CHECK(m.find('\n') == std::string::npos);  // one line
  }
  std::string active = kMinimal;
  active.replace(active.find("folders"), 0, "active = \"nope\"\n");
  CHECK(error_of(active).find("targets.active: 'nope' is not one of targets.folders") != std::string::npos);
  CHECK_THROWS_WITH(load_config("/nonexistent/booth.toml"), "/nonexistent/booth.toml: config file does not exist");
}

// paths.output against the inputs (check_output_dir): a booth whose results
// folder is a target folder, inside one, the active clip's folder or the takes
// folder could replace an input with a result. Real folders: the check
// resolves symlinks and reads the active target's target.json.
TEST_CASE("config: paths.output that could replace an input is refused, naming the file, line, key and folder",
          "[daemon][config]") {
  const std::string dir = test::fresh_dir("output-check");
  const std::string a = dir + "/targets/a", kiosk = dir + "/targets/kiosk", clips = dir + "/clips";
  fs::create_directories(a);
  fs::create_directories(kiosk);
  fs::create_directories(clips);
  fs::create_directories(dir + "/state/takes");
  test::write_text(clips + "/actor.mp4", "");
  Track t;  // a prepared target's record of its original clip (prepare_target writes the absolute path)
  t.video = clips + "/actor.mp4";
  t.width = t.height = 320;
  t.fps = 30;
  t.save(a + "/target.json");
  fs::create_directory_symlink(a, dir + "/link-to-a");
  const auto config = [&](const std::string& output, const std::string& active) {
    return "[camera]\nspec = \"file:clip.mp4\"\n[trigger]\nspec = \"script:events.txt\"\n[targets]\nfolders = [\"" + a +
           "\", \"" + kiosk + "\"]\nactive = \"" + active + "\"\n[paths]\nstate = \"" + dir + "/state\"\noutput = \"" +
           output + "\"\n";
  };
  const auto problem = [&](const std::string& output, const std::string& active = "a") -> std::string {
    try {
      check_output_dir(parse_config(config(output, active), "booth.toml"));
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  // Each case: paths.output and what the message must say after "booth.toml:10: paths.output: '<output>' ".
  const std::vector<std::pair<std::string, std::string>> refused = {
      {a, "is the prepared target folder '" + a + "' (targets.folders)"},
      {a + "/results", "is inside the prepared target folder '" + a + "'"},
      {a + "/x/y/z", "is inside the prepared target folder '" + a + "'"},
      {kiosk + "/", "is the prepared target folder '" + kiosk + "'"},
      {a + "/../kiosk/results", "is inside the prepared target folder '" + kiosk + "'"},
      {dir + "/link-to-a/results", "is inside the prepared target folder '" + a + "'"},  // a symlink to it
      {clips, "is the folder of the active target's clip '" + clips + "/actor.mp4'"},
      {clips + "/results", "is inside the folder of the active target's clip"},
      {dir + "/state/takes", "is the takes folder '" + dir + "/state/takes' (paths.state/takes)"},
      {dir + "/state/takes/", "is the takes folder"},
      {dir + "/state/./takes", "is the takes folder"},
  };
  for (const auto& [output, expected] : refused) {
    const std::string m = problem(output);
    INFO(output << " -> " << m);
    CHECK(m.find("booth.toml:10: paths.output: '" + output + "' " + expected) == 0);
    CHECK(m.find("; choose another folder") != std::string::npos);
    CHECK(m.find('\n') == std::string::npos);  // one line
  }
  // Beside the inputs, above them, or the state folder itself: nothing there is an input.
  for (const std::string& output : {dir + "/output", dir + "/targets", dir, dir + "/state", dir + "/state/takes/results",
                                   dir + "/targets/a2", dir + "/clips2", dir + "/link-to-a2"}) {
    INFO(output);
    CHECK(problem(output) == "");
  }
  // The clip's folder is the active target's: with the kiosk active (not prepared yet), clips/ is free.
  CHECK(problem(clips, "kiosk") == "");
  CHECK(problem(a, "kiosk").find("is the prepared target folder") != std::string::npos);
  // The default output with no [paths] output key: line 0, as for a missing key.
  Config c = parse_config(config(a, "a"), "booth.toml");
  c.output_dir_line = 0;
  CHECK_THROWS_WITH(check_output_dir(c), Catch::StartsWith("booth.toml:0: paths.output: '" + a + "' is the prepared"));
}

TEST_CASE("faceboothd: an output folder that could replace an input stops it before it starts, exit 1, one line",
          "[daemon][config]") {
  const std::string dir = test::fresh_dir("output-refused");
  const std::string target = dir + "/targets/a";
  fs::create_directories(target);
  const std::string config = dir + "/faceboothd.toml", log = dir + "/faceboothd.log";
  test::write_text(config, "[camera]\nspec = \"file:clip.mp4\"\n[trigger]\nspec = \"script:" + dir +
                               "/events.txt\"\n[targets]\nfolders = [\"" + target + "\"]\n[paths]\noutput = \"" +
                               target + "/results\"\nstate = \"" + dir + "/state\"\n");
  const std::string expected = "faceboothd: " + config + ":8: paths.output: '" + target +
                               "/results' is inside the prepared target folder '" + target + "'";
  for (const std::string check : {" --check", ""}) {
    INFO("faceboothd" << check);
    // Bounded: without the check the daemon would run (and fail later, on the camera).
    const int rc = std::system(("timeout 60 " + std::string(FACEBOOTH_BIN_DIR) + "/faceboothd -c " + config + check +
                                " 2>" + log).c_str());
    REQUIRE(WIFEXITED(rc));
    CHECK(WEXITSTATUS(rc) == 1);
    const std::string text = test::read_text(log);
    CHECK(text.rfind(expected, 0) == 0);
    CHECK(std::count(text.begin(), text.end(), '\n') == 1);  // one line
    CHECK_FALSE(fs::exists(target + "/results"));  // refused before any folder is made
    CHECK_FALSE(fs::exists(dir + "/state"));
  }
}

TEST_CASE("config: the shipped default config is valid", "[daemon][config]") {
  const Config c = load_config(std::string(FACEBOOTH_SOURCE_DIR) + "/systemd/faceboothd.toml");
  CHECK(c.camera.rfind("v4l2:", 0) == 0);
  CHECK(c.trigger.rfind("gpio:", 0) == 0);
  CHECK(c.active_target == "/var/lib/facebooth/targets/default");
  CHECK(c.status.port == 8631);
}

TEST_CASE("job records: round trip, unfinished, unique ids", "[daemon][job]") {
  const std::string dir = test::fresh_dir("jobs");
  Job j;
  j.id = "take-20240101-120000-1";
  j.state = Job::State::Processing;
  j.take = "/s/takes/a.mp4";
  j.track = "/s/takes/a.track.json";
  j.target = "/t/a";
  j.output = "/o/a.mp4";
  j.mask = "mouth";
  j.retime = "off";
  j.audio = "none";
  j.method = "seam";
  j.crf = 20;
  j.core_rings = 4;
  j.membrane = "additive";
  j.parse = "off";
  j.frames = 91;
  j.filled_frames = 2;
  j.tracked_live = 80;
  j.processing_s = 1.25;
  j.streamed = true;
  save_job(dir, j);
  const Job k = load_job(job_path(dir, j.id));
  CHECK(k.id == j.id);
  CHECK(k.state == Job::State::Processing);
  CHECK(k.take == j.take);
  CHECK(k.track == j.track);
  CHECK(k.mask == "mouth");
  CHECK(k.crf == 20);
  CHECK(k.core_rings == 4);
  CHECK(k.membrane == "additive");
  CHECK(k.parse == "off");
  CHECK(k.frames == 91);
  CHECK(k.filled_frames == 2);
  CHECK(k.tracked_live == 80);
  CHECK(k.processing_s == 1.25);
  CHECK(k.streamed);
  CHECK(k.quality.is_null());  // no report yet: none written, none read

  // The quality report round-trips; a record from before it existed still loads.
  Job q = j;
  q.id = "take-20240101-120000-3";
  q.quality = {{"frames", 91}, {"uncovered", {{"total", 0}}}, {"identity", {{"available", false}, {"note", "x"}}}};
  save_job(dir, q);
  CHECK(load_job(job_path(dir, q.id)).quality == q.quality);
  fs::remove(job_path(dir, q.id));

  Job done = j;
  done.id = "take-20240101-120000-2";
  done.state = Job::State::Done;
  save_job(dir, done);
  Job failed = j;
  failed.id = "take-20240101-110000-1";
  failed.state = Job::State::Failed;
  save_job(dir, failed);
  Job rec = j;
  rec.id = "take-20240101-100000-1";
  rec.state = Job::State::Recorded;
  save_job(dir, rec);
  CHECK(load_jobs(dir).size() == 4);
  const auto open = unfinished(dir);
  REQUIRE(open.size() == 2);
  CHECK(open[0].id == rec.id);  // oldest first
  CHECK(open[1].id == j.id);
  // No temporaries left beside the records.
  for (const auto& e : fs::directory_iterator(fs::path(dir) / "jobs")) CHECK(e.path().extension() == ".json");

  std::set<std::string> ids;
  for (int i = 0; i < 5; ++i) {
    Job n;
    n.id = new_job_id(dir, dir);
    n.state = Job::State::Recording;
    save_job(dir, n);
    ids.insert(n.id);
  }
  CHECK(ids.size() == 5);

  test::write_text(job_path(dir, "take-bad"), "{\"id\": 3}");
  CHECK_THROWS_WITH(load_job(job_path(dir, "take-bad")), Catch::Contains("take-bad.json: bad job record"));
  // Numbers a conversion cannot hold are bad records, not undefined behaviour.
  {
    Job ok;
    ok.id = "take-num";
    ok.state = Job::State::Done;
    save_job(dir, ok);
    const std::string file = job_path(dir, ok.id);
    const nlohmann::json saved = nlohmann::json::parse(test::read_text(file));
    const std::vector<std::pair<std::string, std::string>> cases = {
        {"crf", "crf is not an integer"}, {"core_rings", "core_rings is out of range"}, {"frames", "frames is not an integer"}};
    for (const auto& [key, message] : cases) {
      nlohmann::json bad = saved;
      if (key == "crf") bad["options"]["crf"] = 1e300;
      if (key == "core_rings") bad["options"]["core_rings"] = 99999999999LL;
      if (key == "frames") bad["frames"] = "many";
      test::write_text(file, bad.dump());
      CHECK_THROWS_WITH(load_job(file), Catch::Contains("take-num.json: bad job record (" + message));
    }
    test::write_text(file, saved.dump());
    CHECK(load_job(file).crf == 18);
  }
}

TEST_CASE("status: transitions in the file and in history", "[daemon][status]") {
  const std::string dir = test::fresh_dir("status");
  StatusBoard b(dir);
  b.set_state("idle", "waiting");
  b.set_state("recording", "3 s", "take-1");
  b.set_progress(0.5, "recording", 1.5);
  b.set_state("processing", "replay", "take-1");
  b.result("/o/take-1.mp4");
  b.set_state("idle", "waiting");
  const auto j = nlohmann::json::parse(test::read_text(dir + "/status.json"));
  CHECK(j["state"] == "idle");
  CHECK(j["last_result"] == "/o/take-1.mp4");
  CHECK(j["takes_done"] == 1);
  std::vector<std::string> states;
  for (const auto& h : j["history"]) states.push_back(h["state"]);
  CHECK(states == std::vector<std::string>{"idle", "recording", "processing", "idle"});
  CHECK(nlohmann::json::parse(b.json())["pid"] == static_cast<int64_t>(getpid()));
}

// The status server's tests (routes, httplib, sockets, modes): test_daemon_security.cpp.
