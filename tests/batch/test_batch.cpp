// facebooth batch: the manifest's checks, the results file and
// what makes a shot current, the Slurm array script, and the local workers
// end to end on short generated clips.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "firmware-app/batch/manifest.h"
#include "firmware-app/batch/results.h"
#include "firmware-app/batch/runner.h"
#include "firmware-app/batch/slurm.h"
#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "tests/fixtures/fixture_test_util.h"

using namespace facebooth;
using namespace facebooth::batch;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const fs::path& test_root() {
  static const fs::path root = fs::temp_directory_path() / ("facebooth-test-batch-" + std::to_string(::getpid()));
  return root;
}
// This process's folders go when it ends (ctest runs each case in its own process).
struct RemoveRoot {
  RemoveRoot() { (void)test_root(); }  // the path first: destroyed after this
  ~RemoveRoot() {
    std::error_code ec;
    fs::remove_all(test_root(), ec);
  }
} remove_root;

fs::path fresh_dir(const std::string& name) {
  const fs::path d = test_root() / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

std::vector<std::string> lines_of(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string l;
  while (std::getline(ss, l)) out.push_back(l);
  return out;
}

// The problems, one a line (a ManifestError), or the one-line Error.
std::string load_error(const fs::path& manifest) {
  try {
    (void)load_manifest(manifest.string());
  } catch (const ManifestError& e) {
    std::string all;
    for (const auto& p : e.problems()) all += p + "\n";
    return all;
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

struct Run {
  int status = -1;
  std::string out;
};
Run run(const std::string& cmd) {
  Run r;
  FILE* f = ::popen((cmd + " 2>&1").c_str(), "r");
  REQUIRE(f);
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0) r.out.append(buf.data(), n);
  const int st = ::pclose(f);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}
std::string q(const std::string& s) { return "'" + s + "'"; }
const std::string kFacebooth = std::string(FACEBOOTH_BIN_DIR) + "/facebooth";

// A short face clip (8 frames, 320x320) of the fixture photo.
void face_clip(const fs::path& p, uint64_t seed, int frames = 8) {
  facebooth::fixtures::FixtureSpec s;
  s.photo = fbtest::require_photo("astronaut.png");
  s.frames = frames;
  s.seed = seed;
  const auto clip = facebooth::fixtures::generate(s, fbtest::detector());
  VideoWriterOptions o;
  o.fps = s.fps;
  VideoWriter w(p.string(), s.width, s.height, o);
  for (const cv::Mat& im : clip.images) w.write(im);
  w.finish();
}

}  // namespace

TEST_CASE("a manifest is checked whole: one line per problem, each naming its shot") {
  const fs::path d = fresh_dir("problems");
  write(d / "a.mp4", "not decoded by the checks");
  write(d / "b.mp4", "x");
  fs::create_directories(d / "notprepared");
  write(d / "out" / "one.mp4", "an earlier result");
  fs::create_symlink(d / "out" / "one.mp4", d / "alias.mp4");
  write(d / "m.toml", R"(
[defaults]
retime = "sideways"
[[shot]]
id = "one"
source = "a.mp4"
target = "b.mp4"
output = "out/one.mp4"
[[shot]]
id = "two"
source = "missing.mp4"
target = "notprepared"
output = "alias.mp4"
maks = "eyes"
[[shot]]
id = "one"
source = "a.mp4"
target = "b.mp4"
output = "b.mp4"
core_rings = 99
[[shot]]
id = "bad/id"
target = "b.mp4"
output = "x.mp4"
)");
  const std::string e = load_error(d / "m.toml");
  const auto ls = lines_of(e);
  INFO(e);
  REQUIRE(ls.size() == 10);
  const std::string m = (d / "m.toml").string();
  auto has = [&](const std::string& a, const std::string& b) {
    return std::count_if(ls.begin(), ls.end(), [&](const std::string& l) {
             return l.find(m + ": " + a) != std::string::npos && l.find(b) != std::string::npos;
           }) == 1;
  };
  CHECK(has("defaults:", "expected source, target or off"));
  CHECK(has("shot 'two':", "missing.mp4 does not exist"));
  CHECK(has("shot 'two':", "not a prepared target (no target.json)"));
  CHECK(has("shot 'two':", "unknown key 'maks'"));
  CHECK(has("shot 'two':", "is also the output of shot 'one'"));  // a symlink to one's output
  CHECK(has("shot 'one':", "used by an earlier shot"));
  CHECK(has("shot 'one':", "'core_rings' must be an integer in [0, 20]"));
  CHECK(has("shot 'one':", "is the same file as the input"));  // output b.mp4 is a target
  CHECK(has("shot 4:", "id 'bad/id' must be"));
  CHECK(has("shot 4:", "no 'source'"));

  write(d / "broken.toml", "[[shot]]\nid = \"x\nsource = 1\n");
  CHECK_THAT(load_error(d / "broken.toml"), Catch::Contains((d / "broken.toml").string() + ":2:") &&
                                                Catch::Contains("not valid TOML"));
  write(d / "empty.json", "{}");
  CHECK_THAT(load_error(d / "empty.json"), Catch::Contains("no shots"));
  CHECK_THAT(load_error(d / "m.yaml"), Catch::Contains("manifest does not exist"));
}

TEST_CASE("TOML and JSON manifests read the same: defaults, overrides, paths from the manifest's folder") {
  const fs::path d = fresh_dir("forms");
  write(d / "clips" / "s.mp4", "s");
  write(d / "clips" / "t.mp4", "t");
  write(d / "mask.png", "p");
  write(d / "m.toml", R"(
work = "state"
[defaults]
mask = "mouth"
audio = "source"
crf = 20
[[shot]]
id = "a"
source = "clips/s.mp4"
target = "clips/t.mp4"
output = "out/a.mp4"
[[shot]]
id = "b"
source = "clips/s.mp4"
target = "clips/t.mp4"
output = "out/b.mp4"
mask = "mask.png"
retime = "off"
quality = false
)");
  write(d / "m.json", R"({"work": "state", "defaults": {"mask": "mouth", "audio": "source", "crf": 20},
    "shot": [{"id": "a", "source": "clips/s.mp4", "target": "clips/t.mp4", "output": "out/a.mp4"},
             {"id": "b", "source": "clips/s.mp4", "target": "clips/t.mp4", "output": "out/b.mp4",
              "mask": "mask.png", "retime": "off", "quality": false}]})");
  for (const char* name : {"m.toml", "m.json"}) {
    const Manifest m = load_manifest((d / name).string());
    REQUIRE(m.shots.size() == 2);
    CHECK(m.work_dir == (d / "state").string());
    CHECK(m.results_path() == (d / "state" / "results.json").string());
    CHECK(m.shots[0].index == 0);
    CHECK(m.shots[1].index == 1);
    CHECK(m.shots[0].source == (d / "clips" / "s.mp4").string());
    CHECK(m.shots[0].output == (d / "out" / "a.mp4").string());
    CHECK(m.shots[0].target_is_video);
    CHECK(m.shots[0].options.mask == "mouth");
    CHECK(m.shots[0].options.audio == "source");
    CHECK(m.shots[0].options.retime == "source");
    CHECK(m.shots[0].options.crf == 20);
    CHECK(m.shots[1].options.mask == (d / "mask.png").string());
    CHECK(m.shots[1].options.painted_mask());
    CHECK(m.shots[1].options.retime == "off");
    CHECK(m.shots[1].options.audio == "source");
    CHECK(m.shots[0].options.quality);
    CHECK_FALSE(m.shots[1].options.quality);
    CHECK(m.shot("b").output == (d / "out" / "b.mp4").string());
  }
  // Both shots share a target clip and a model: one prepared folder.
  const Manifest m = load_manifest((d / "m.toml").string());
  CHECK(prepared_dir(m, m.shots[0]) == prepared_dir(m, m.shots[1]));
  CHECK(fs::path(prepared_dir(m, m.shots[0])).parent_path() == d / "state" / "prepared");
  // A changed clip is another folder, never the stale one.
  const std::string before = prepared_dir(m, m.shots[0]);
  std::this_thread::sleep_for(std::chrono::milliseconds(10));
  write(d / "clips" / "t.mp4", "t, re-graded");
  CHECK(prepared_dir(m, m.shots[0]) != before);
}

TEST_CASE("array_spec: consecutive shots as ranges, the running limit as %M") {
  CHECK(array_spec({0, 1, 2, 5}, 2) == "0-2,5%2");
  CHECK(array_spec({3}, 0) == "3");
  CHECK(array_spec({0, 2, 4, 5, 6, 9, 10}, 0) == "0,2,4-6,9-10");
}

TEST_CASE("a shot is current only while its output and every input hash are as recorded") {
  const fs::path d = fresh_dir("current");
  write(d / "s.mp4", "source bytes");
  write(d / "t.mp4", "target bytes");
  write(d / "model.fbm", "model bytes");
  write(d / "m.toml",
        "[defaults]\nmodel = \"model.fbm\"\n[[shot]]\nid = \"a\"\nsource = \"s.mp4\"\ntarget = \"t.mp4\"\n"
        "output = \"a.mp4\"\n");
  Manifest m = load_manifest((d / "m.toml").string());
  const Shot& s = m.shots[0];
  CHECK(why_not_current(json(), s) == "never run");
  write(d / "a.mp4", "result bytes");
  json rec = {{"id", "a"}, {"status", "done"}, {"output", s.output}, {"output_hash", file_hash(s.output)},
              {"inputs", shot_inputs(s)}};
  CHECK(why_not_current(rec, s).empty());
  CHECK(file_hash(s.source).size() == 16);
  CHECK(file_hash(s.source) != file_hash(s.target));
  update_record(m, rec);
  CHECK(current(record_of(read_results(m), "a"), s));

  json failed = rec;
  failed["status"] = "failed";
  CHECK(why_not_current(failed, s) == "failed");
  std::this_thread::sleep_for(std::chrono::milliseconds(10));
  write(d / "s.mp4", "another take");
  CHECK(why_not_current(rec, s) == "source changed");
  write(d / "s.mp4", "source bytes");  // the same bytes again: current again
  CHECK(why_not_current(rec, s).empty());
  write(d / "model.fbm", "a rebuilt model");
  CHECK(why_not_current(rec, s) == "model changed");
  write(d / "model.fbm", "model bytes");
  write(d / "a.mp4", "truncated");
  CHECK(why_not_current(rec, s) == "output changed since");
  fs::remove(d / "a.mp4");
  CHECK(why_not_current(rec, s) == "output missing");
  write(d / "a.mp4", "result bytes");
  Shot other = s;
  other.options.crf = 30;
  CHECK(why_not_current(rec, other) == "options changed");
}

TEST_CASE("the results file: concurrent writers lose no record, a corrupt file is an error, not a reset") {
  const fs::path d = fresh_dir("results");
  write(d / "s.mp4", "s");
  write(d / "m.toml", "[[shot]]\nid = \"a\"\nsource = \"s.mp4\"\ntarget = \"s.mp4\"\noutput = \"o.mp4\"\n");
  const Manifest m = load_manifest((d / "m.toml").string());
  constexpr int kWriters = 6, kEach = 15;
  std::vector<pid_t> kids;
  for (int w = 0; w < kWriters; ++w) {
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      int rc = 0;
      try {
        for (int k = 0; k < kEach; ++k) update_record(m, {{"id", "w" + std::to_string(w)}, {"n", k}});
      } catch (...) {
        rc = 1;
      }
      _exit(rc);
    }
    kids.push_back(pid);
  }
  for (pid_t p : kids) {
    int st = 0;
    REQUIRE(::waitpid(p, &st, 0) == p);
    CHECK((WIFEXITED(st) && WEXITSTATUS(st) == 0));
  }
  const json r = read_results(m);
  REQUIRE(r["shots"].size() == kWriters);
  for (int w = 0; w < kWriters; ++w) CHECK(r["shots"]["w" + std::to_string(w)]["n"] == kEach - 1);
  CHECK(r["manifest"] == m.path);
  write(m.results_path(), "{\"shots\": [");
  CHECK_THROWS_WITH(read_results(m), Catch::Contains(m.results_path()) && Catch::Contains("corrupt results file"));
}

TEST_CASE("the Slurm scripts: one array task per pending shot by its index, the prepare job first") {
  const fs::path d = fresh_dir("slurm");
  write(d / "s.mp4", "s");
  write(d / "t.mp4", "t");
  std::string toml;
  for (int i = 0; i < 4; ++i)
    toml += "[[shot]]\nid = \"s" + std::to_string(i) + "\"\nsource = \"s.mp4\"\ntarget = \"t.mp4\"\noutput = \"o" +
            std::to_string(i) + ".mp4\"\n";
  write(d / "m.toml", toml);
  const Manifest m = load_manifest((d / "m.toml").string());
  // Shot 1 is current: it gets no task.
  write(d / "o1.mp4", "done");
  update_record(m, {{"id", "s1"}, {"status", "done"}, {"output", m.shots[1].output},
                    {"output_hash", file_hash(m.shots[1].output)}, {"inputs", shot_inputs(m.shots[1])}});
  SlurmOptions o;
  o.partition = "gpu";
  o.max_running = 2;
  o.executable = "/opt/fb/bin/facebooth";
  const SlurmScripts s = write_slurm_scripts(m, o);
  CHECK(s.array == "0,2-3%2");
  CHECK(s.tasks == 3);
  REQUIRE(fs::exists(s.shots));
  REQUIRE(fs::exists(s.prepare));
  std::ifstream in(s.shots);
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  CHECK_THAT(text, Catch::StartsWith("#!/bin/sh\n"));
  CHECK_THAT(text, Catch::Contains("#SBATCH --array=0,2-3%2\n"));
  CHECK_THAT(text, Catch::Contains("#SBATCH --partition=gpu\n"));
  CHECK_THAT(text, Catch::Contains("#SBATCH --output=" + m.logs_dir() + "/slurm-%A_%a.out\n"));
  CHECK_THAT(text, Catch::Contains("exec '/opt/fb/bin/facebooth' batch '" + m.path + "' --task \"$SLURM_ARRAY_TASK_ID\"\n"));
  std::ifstream pin(s.prepare);
  const std::string ptext((std::istreambuf_iterator<char>(pin)), {});
  CHECK_THAT(ptext, Catch::Contains("exec '/opt/fb/bin/facebooth' batch '" + m.path + "' --prepare\n"));
  CHECK((fs::status(s.shots).permissions() & fs::perms::owner_exec) != fs::perms::none);
  // Everything current: nothing to write.
  for (size_t i : {0, 2, 3}) {
    write(m.shots[i].output, "done");
    update_record(m, {{"id", m.shots[i].id}, {"status", "done"}, {"output", m.shots[i].output},
                      {"output_hash", file_hash(m.shots[i].output)}, {"inputs", shot_inputs(m.shots[i])}});
  }
  CHECK(write_slurm_scripts(m, o).shots.empty());
  const auto st = status_lines(m);
  REQUIRE(st.size() == 5);
  CHECK_THAT(st[4], Catch::StartsWith("4 shots: 4 done, 0 stale, 0 failed, 0 running, 0 pending"));
}

TEST_CASE("facebooth batch --jobs 2: shots in child processes, one prepare per target, results, resume") {
  const fs::path d = fresh_dir("local");
  face_clip(d / "take1.mp4", 5);
  face_clip(d / "take2.mp4", 9);
  face_clip(d / "plate.mp4", 31);
  write(d / "not_a_video.mp4", "this is text");
  write(d / "m.toml", R"(
[defaults]
quality_stride = 4
[[shot]]
id = "one"
source = "take1.mp4"
target = "plate.mp4"
output = "out/one.mp4"
[[shot]]
id = "two"
source = "take2.mp4"
target = "plate.mp4"
output = "out/two.mp4"
method = "classic"
[[shot]]
id = "bad"
source = "not_a_video.mp4"
target = "plate.mp4"
output = "out/bad.mp4"
)");
  const std::string cmd = q(kFacebooth) + " batch " + q((d / "m.toml").string());
  const Run r = run(cmd + " --jobs 2");
  INFO(r.out);
  CHECK(r.status == 1);  // one shot failed
  CHECK_THAT(r.out, Catch::Contains("3 shots, 0 current (skipped), 3 to run on 2 workers"));
  CHECK_THAT(r.out, Catch::Contains("1 shot failed"));
  const Manifest m = load_manifest((d / "m.toml").string());
  const json res = read_results(m);
  INFO(res.dump(1));
  // One prepared folder for the one target clip, shared by the three shots.
  std::vector<fs::path> prepared;
  for (const auto& e : fs::directory_iterator(d / "m.batch" / "prepared")) prepared.push_back(e.path());
  REQUIRE(prepared.size() == 1);
  CHECK(fs::exists(prepared[0] / "target.json"));
  for (const char* id : {"one", "two"}) {
    const json rec = record_of(res, id);
    REQUIRE(rec.value("status", "") == "done");
    const std::string out = (d / "out" / (std::string(id) + ".mp4")).string();
    CHECK(rec["output"] == out);
    CHECK(probe(out).frame_count == 8);  // one frame per target frame
    CHECK(rec["frames"] == 8);
    CHECK(rec["output_hash"] == file_hash(out));
    CHECK(rec["inputs"]["target"] == file_hash((d / "plate.mp4").string()));
    CHECK(rec["prepared"] == prepared[0].string());
    CHECK(rec["quality"]["frames"] == 8);
    CHECK(rec["quality"]["face_frames"].get<int>() >= 6);
    CHECK(rec["quality"]["psnr_background"]["pooled"].get<double>() > 30);
    CHECK(rec["seconds"]["total"].get<double>() > 0);
    CHECK(fs::exists(d / "m.batch" / "logs" / (std::string(id) + ".log")));
  }
  CHECK(record_of(res, "two")["options"]["method"] == "classic");
  const json bad = record_of(res, "bad");
  CHECK(bad["status"] == "failed");
  CHECK_THAT(bad.value("error", ""), Catch::Contains("not_a_video.mp4"));
  CHECK_FALSE(fs::exists(d / "out" / "bad.mp4"));  // no half output under the final name
  for (const auto& e : fs::directory_iterator(d / "out")) CHECK(e.path().filename().string()[0] != '.');

  // A rerun runs only the failed shot; the done ones stay as they were.
  const auto mtime = fs::last_write_time(d / "out" / "one.mp4");
  const Run again = run(cmd + " --jobs 2 -q");
  CHECK(again.status == 1);
  CHECK(fs::last_write_time(d / "out" / "one.mp4") == mtime);
  // The bad shot replaced by a good one: only it runs.
  fs::copy_file(d / "take1.mp4", d / "not_a_video.mp4", fs::copy_options::overwrite_existing);
  const Run fixed = run(cmd + " --jobs 2");
  INFO(fixed.out);
  CHECK(fixed.status == 0);
  CHECK_THAT(fixed.out, Catch::Contains("3 shots, 2 current (skipped), 1 to run"));
  CHECK(fs::last_write_time(d / "out" / "one.mp4") == mtime);
  CHECK(probe((d / "out" / "bad.mp4").string()).frame_count == 8);
  const Run skip = run(cmd);
  CHECK(skip.status == 0);
  CHECK_THAT(skip.out, Catch::Contains("3 shots, 3 current (skipped), 0 to run"));
  // --status: every shot done; a touched input makes its shot stale.
  const Run st = run(cmd + " --status");
  INFO(st.out);
  CHECK(st.status == 0);
  CHECK_THAT(st.out, Catch::Contains("3 shots: 3 done, 0 stale, 0 failed, 0 running, 0 pending"));
  face_clip(d / "take2.mp4", 10);
  const Run st2 = run(cmd + " --status");
  CHECK_THAT(st2.out, Catch::Contains("two: stale (source changed)"));
  // Bad input fails before anything runs, one line a problem.
  write(d / "m2.toml", "[[shot]]\nid = \"x\"\nsource = \"nope.mp4\"\ntarget = \"plate.mp4\"\noutput = \"plate.mp4\"\n");
  const Run invalid = run(q(kFacebooth) + " batch " + q((d / "m2.toml").string()));
  CHECK(invalid.status == 1);
  CHECK_THAT(invalid.out, Catch::Contains("shot 'x': source " + (d / "nope.mp4").string() + " does not exist"));
  CHECK_THAT(invalid.out, Catch::Contains("shot 'x': " + (d / "plate.mp4").string() + ": is the same file as the input"));
  CHECK(lines_of(invalid.out).size() == 3);  // a line a problem, then the summary
  CHECK_THAT(invalid.out, Catch::Contains("2 problems in the manifest (above); nothing was run"));
  CHECK_FALSE(fs::exists(d / "m2.batch"));
}

TEST_CASE("a worker that crashes, or ends without recording, fails its shot alone and says how") {
  const fs::path d = fresh_dir("crash");
  write(d / "s.mp4", "s");
  std::string toml;
  for (int i = 0; i < 3; ++i)
    toml += "[[shot]]\nid = \"s" + std::to_string(i) + "\"\nsource = \"s.mp4\"\ntarget = \"plate.mp4\"\noutput = \"o" +
            std::to_string(i) + ".mp4\"\n";
  write(d / "plate.mp4", "p");
  write(d / "m.toml", toml);
  const Manifest m = load_manifest((d / "m.toml").string());
  // A stand-in for facebooth (`batch M --task I --progress-fd 3`): its prepares succeed, shot 0
  // segfaults, shot 1 exits 0 without a record, shot 2 exits 3 without one.
  const fs::path worker = d / "worker.sh";
  write(worker, "#!/bin/sh\n"
                "echo \"worker $*\"\n"
                "[ \"$3\" = --prepare-target ] && exit 0\n"
                "echo 0.5 >&3\n"
                "case $4 in 0) kill -SEGV $$ ;; 1) exit 0 ;; esac\n"
                "exit 3\n");
  fs::permissions(worker, fs::perms::owner_all);
  LocalOptions o;
  o.jobs = 2;
  o.run.quiet = true;
  o.executable = worker.string();
  CHECK(run_local(m, o) == 3);
  const json r = read_results(m);
  INFO(r.dump(1));
  CHECK_THAT(record_of(r, "s0").value("error", ""),
             Catch::Contains("the worker killed by signal 11") && Catch::Contains(m.logs_dir() + "/s0.log"));
  CHECK_THAT(record_of(r, "s1").value("error", ""), Catch::Contains("exited 0 without recording the shot as done"));
  CHECK_THAT(record_of(r, "s2").value("error", ""), Catch::Contains("the worker exit status 3"));
  for (const char* id : {"s0", "s1", "s2"}) CHECK(record_of(r, id)["status"] == "failed");
  std::ifstream log(m.logs_dir() + "/s2.log");
  std::string first;
  std::getline(log, first);
  CHECK(first == "worker batch " + m.path + " --task 2 --progress-fd 3");
}
