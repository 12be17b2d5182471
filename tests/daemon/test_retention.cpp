// faceboothd privacy: the [privacy] config, the retention purge and the
// visitor's "delete my video" (firmware-app/daemon/retention.h) — what is
// deleted when, in which order, and that a SIGKILL in the middle of a purge
// leaves nothing that breaks resume.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/daemon.h"
#include "firmware-app/daemon/job.h"
#include "firmware-app/daemon/retention.h"
#include "pipeline/common/error.h"
#include "tests/daemon/booth.h"
#include "tests/daemon/daemon_test_util.h"

extern char** environ;

using namespace facebooth;
using namespace facebooth::daemon;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

const std::string kMinimal = R"(
[camera]
spec = "file:clip.mp4?pace=real"
[trigger]
spec = "script:events.txt"
[targets]
folders = ["/t/a"]
)";

std::string error_of(const std::string& text) {
  try {
    parse_config(text, "booth.toml");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// The file's modification time `hours` ago.
void age(const std::string& path, double hours) {
  timespec t[2];
  ::clock_gettime(CLOCK_REALTIME, &t[0]);
  t[0].tv_sec -= static_cast<time_t>(hours * 3600);
  t[1] = t[0];
  REQUIRE(::utimensat(AT_FDCWD, path.c_str(), t, 0) == 0);
}

bool exists(const std::string& p) { return fs::exists(p); }

struct Booth {
  Config cfg;
  std::string takes, jobs, output;
  std::string take(const std::string& id) const { return takes + "/" + id + ".mp4"; }
  std::string track(const std::string& id) const { return takes + "/" + id + ".track.json"; }
  std::string result(const std::string& id) const { return output + "/" + id + ".mp4"; }
  std::string record(const std::string& id) const { return jobs + "/" + id + ".json"; }
};

Booth booth_at(const std::string& dir, double keep_takes_h, double keep_results_h) {
  Booth b;
  b.cfg.state_dir = dir + "/state";
  b.cfg.output_dir = dir + "/output";
  b.cfg.targets = {dir + "/target"};
  b.cfg.active_target = b.cfg.targets[0];
  b.cfg.privacy.keep_takes_h = keep_takes_h;
  b.cfg.privacy.keep_results_h = keep_results_h;
  b.takes = b.cfg.state_dir + "/takes";
  b.jobs = b.cfg.state_dir + "/jobs";
  b.output = b.cfg.output_dir;
  fs::create_directories(b.takes);
  fs::create_directories(b.jobs);
  fs::create_directories(b.output);
  return b;
}

// A job record with its files (take, track, result as asked), all `hours` old.
Job add_job(const Booth& b, const std::string& id, Job::State state, bool take, bool track, bool result, double hours) {
  Job j;
  j.id = id;
  j.state = state;
  j.take = take ? b.take(id) : "";
  j.track = track ? b.track(id) : "";
  j.output = result || state != Job::State::Done ? b.result(id) : "";
  j.target = b.cfg.targets[0];
  j.mask = "face";
  j.retime = "source";
  j.audio = "none";
  j.method = "seam";
  save_job(b.cfg.state_dir, j);
  if (take) test::write_text(b.take(id), "take of " + id);
  if (track) test::write_text(b.track(id), "{}");
  if (result) test::write_text(b.result(id), "result of " + id);
  for (const std::string& p : {b.take(id), b.track(id), b.result(id), b.record(id)}) {
    if (exists(p)) age(p, hours);
  }
  return j;
}

// Every finished record points only at files that exist (retention.h: the
// record is rewritten before its files go), but a failed job's output.
std::vector<std::string> dangling_pointers(const std::string& state_dir) {
  std::vector<std::string> bad;
  for (const Job& j : load_jobs(state_dir)) {
    if (j.state != Job::State::Done && j.state != Job::State::Failed) continue;
    // (A failed job's output names the result it never wrote.)
    const bool done = j.state == Job::State::Done;
    for (const std::string* p : {&j.take, &j.track, done ? &j.output : &j.take})
      if (!p->empty() && !exists(*p)) bad.push_back(j.id + " -> " + *p);
  }
  return bad;
}

pid_t spawn(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = -1;
  REQUIRE(::posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ) == 0);
  return pid;
}

int wait_exit(pid_t pid) {
  int st = 0;
  ::waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -WTERMSIG(st);
}

}  // namespace

TEST_CASE("config: [privacy] and [share]: defaults, values, one-line errors", "[daemon][config][privacy]") {
  const Config c = parse_config(kMinimal, "booth.toml");
  CHECK(c.privacy.keep_takes_h == 0);
  CHECK(c.privacy.keep_results_h == 24);
  CHECK(c.privacy.purge_every_min == 5);
  CHECK_FALSE(c.share.enabled);
  CHECK(c.share.expires_min == 30);
  CHECK(c.share.max_downloads == 5);

  const Config k = parse_config(kMinimal + "[privacy]\nkeep_takes_h = 2.5\nkeep_results_h = inf\npurge_every_min = 1\n"
                                           "[status]\nlisten = \"127.0.0.1:8631\"\n[share]\nlisten = \"0.0.0.0:8633\"\n"
                                           "url = \"http://booth.local:8633/\"\nexpires_min = 10\nmax_downloads = 3\n",
                                "booth.toml");
  CHECK(k.privacy.keep_takes_h == 2.5);
  CHECK(std::isinf(k.privacy.keep_results_h));
  CHECK(k.privacy.purge_every_min == 1);
  CHECK(k.share.enabled);
  CHECK(k.share.host == "0.0.0.0");
  CHECK(k.share.port == 8633);
  CHECK(k.share.url == "http://booth.local:8633");  // the trailing '/' dropped
  CHECK(k.share.expires_min == 10);
  CHECK(k.share.max_downloads == 3);

  const std::string status = "[status]\nlisten = \"127.0.0.1:8631\"\n";
  CHECK(error_of(kMinimal + "[privacy]\nkeep_takes_h = -1\n") == "booth.toml:9: privacy.keep_takes_h: -1 is out of range [0, inf]");
  CHECK(error_of(kMinimal + "[privacy]\nkeep_results_h = 0\n") ==
        "booth.toml:9: privacy.keep_results_h: 0 is out of range [0.0001, inf]");
  CHECK(error_of(kMinimal + "[privacy]\nkeep_results_h = \"24\"\n") == "booth.toml:9: privacy.keep_results_h: must be a number");
  CHECK(error_of(kMinimal + "[privacy]\nforever = true\n") ==
        "booth.toml:9: privacy.forever: unknown key (known in [privacy]: keep_results_h, keep_takes_h, purge_every_min)");
  CHECK(error_of(kMinimal + "[share]\nlisten = \"0.0.0.0:8633\"\n") ==
        "booth.toml:9: share.listen: the links are shown on the kiosk page: set status.listen too");
  CHECK(error_of(kMinimal + status + "[share]\nlisten = \"booth.local:8633\"\n") ==
        "booth.toml:11: share.listen: 'booth.local:8633' is not <IPv4 address>:<port> (e.g. 0.0.0.0:8633)");
  CHECK(error_of(kMinimal + status + "[share]\nlisten = \"0.0.0.0:0\"\n") ==
        "booth.toml:11: share.listen: '0.0.0.0:0': port must be 1..65535");
  CHECK(error_of(kMinimal + status + "[share]\nlisten = \"0.0.0.0:8631\"\n") ==
        "booth.toml:11: share.listen: '0.0.0.0:8631' is the status listener's port");
  CHECK(error_of(kMinimal + status + "[share]\nlisten = \"0.0.0.0:8633\"\nurl = \"ftp://x\"\n") ==
        "booth.toml:12: share.url: 'ftp://x' must start with http:// or https://");
  CHECK(error_of(kMinimal + status + "[share]\nlisten = \"0.0.0.0:8633\"\nurl = \"http://x/<script>\"\n") ==
        "booth.toml:12: share.url: 'http://x/<script>' has a character a link cannot carry");
  CHECK(error_of(kMinimal + status + "[share]\nlisten = \"0.0.0.0:8633\"\nmax_downloads = 0\n") ==
        "booth.toml:12: share.max_downloads: 0 is out of range [1, 1000]");
}

TEST_CASE("retention purge: requested deletions, ages, orphans, and unfinished jobs and unreadable records untouched",
          "[daemon][privacy]") {
  const std::string dir = test::fresh_dir("purge");
  const Booth b = booth_at(dir, 1, 24);
  // fresh: 10 min old, all kept. young: take 2 h old (past keep_takes_h), result kept.
  add_job(b, "take-20240101-000000-1", Job::State::Done, true, true, true, 10.0 / 60);
  add_job(b, "take-20240101-000000-2", Job::State::Done, true, true, true, 2);
  // old: 25 h, the result goes too; failed: a failed take 3 h old.
  add_job(b, "take-20240101-000000-3", Job::State::Done, true, true, true, 25);
  add_job(b, "take-20240101-000000-4", Job::State::Failed, true, true, false, 3);
  // unfinished: recorded 30 h ago (the daemon was off): its take is what resume needs.
  add_job(b, "take-20240101-000000-5", Job::State::Recorded, true, true, false, 30);
  // visitor: asked for deletion 1 min after the take.
  add_job(b, "take-20240101-000000-6", Job::State::Done, false, false, true, 1.0 / 60);
  request_deletion(b.cfg.state_dir, "take-20240101-000000-6");
  CHECK(deletion_requested(b.cfg.state_dir, "take-20240101-000000-6"));
  // A crash between a record's rewrite and the unlink: a cleared pointer, the file still there.
  add_job(b, "take-20240101-000000-7", Job::State::Done, false, false, false, 0.1);
  test::write_text(b.result("take-20240101-000000-7"), "half-deleted");
  // Orphans (no record): an old result, a young one, an old take; and files not the daemon's.
  test::write_text(b.result("take-20231231-000000-1"), "old orphan");
  age(b.result("take-20231231-000000-1"), 30);
  test::write_text(b.result("take-20231231-000000-2"), "young orphan");
  age(b.result("take-20231231-000000-2"), 2);
  test::write_text(b.take("take-20231231-000000-3"), "old orphan take");
  age(b.take("take-20231231-000000-3"), 2);
  test::write_text(b.output + "/notes.txt", "the operator's");
  age(b.output + "/notes.txt", 1000);
  test::write_text(b.output + "/.take-20240101-000000-9.tmp-1-1.mp4", "a temporary (removed at start, not here)");
  age(b.output + "/.take-20240101-000000-9.tmp-1-1.mp4", 1000);
  // An unreadable record, and its old files.
  test::write_text(b.record("take-20240101-000000-8"), "{not json");
  test::write_text(b.result("take-20240101-000000-8"), "kept: its record says nothing");
  age(b.result("take-20240101-000000-8"), 100);

  const PurgeReport r = purge(b.cfg);
  INFO(r.problems.size());
  CHECK(r.visitor_deleted == std::vector<std::string>{"take-20240101-000000-6"});
  // takes: 2, 3, 4 and the orphan take; tracks: 2, 3, 4; results: 3, 6, 7 and the old orphan.
  CHECK(r.takes == 4);
  CHECK(r.tracks == 3);
  CHECK(r.results == 4);
  CHECK(r.records == 0);  // records are kept keep_results_h after their last change
  REQUIRE(r.problems.size() == 1);
  CHECK(r.problems[0].find("take-20240101-000000-8.json") != std::string::npos);

  CHECK(exists(b.take("take-20240101-000000-1")));
  CHECK(exists(b.result("take-20240101-000000-1")));
  CHECK_FALSE(exists(b.take("take-20240101-000000-2")));
  CHECK_FALSE(exists(b.track("take-20240101-000000-2")));
  CHECK(exists(b.result("take-20240101-000000-2")));
  const Job j2 = load_job(b.record("take-20240101-000000-2"));
  CHECK(j2.take.empty());
  CHECK(j2.track.empty());
  CHECK(j2.output == b.result("take-20240101-000000-2"));
  CHECK(j2.deleted_why == "retention");
  CHECK_FALSE(j2.deleted.empty());
  CHECK_FALSE(exists(b.result("take-20240101-000000-3")));
  CHECK(load_job(b.record("take-20240101-000000-3")).output.empty());
  CHECK_FALSE(exists(b.take("take-20240101-000000-4")));
  CHECK(exists(b.take("take-20240101-000000-5")));  // unfinished: untouched
  CHECK(exists(b.track("take-20240101-000000-5")));
  CHECK(load_job(b.record("take-20240101-000000-5")).take == b.take("take-20240101-000000-5"));
  CHECK_FALSE(exists(b.result("take-20240101-000000-6")));
  const Job j6 = load_job(b.record("take-20240101-000000-6"));
  CHECK(j6.output.empty());
  CHECK(j6.deleted_why == "visitor");
  CHECK_FALSE(deletion_requested(b.cfg.state_dir, "take-20240101-000000-6"));
  CHECK_FALSE(exists(b.result("take-20240101-000000-7")));
  CHECK_FALSE(exists(b.result("take-20231231-000000-1")));
  CHECK(exists(b.result("take-20231231-000000-2")));
  CHECK_FALSE(exists(b.take("take-20231231-000000-3")));
  CHECK(exists(b.output + "/notes.txt"));
  CHECK(exists(b.output + "/.take-20240101-000000-9.tmp-1-1.mp4"));
  CHECK(exists(b.result("take-20240101-000000-8")));
  fs::remove(b.record("take-20240101-000000-8"));  // (load_jobs below reads every record)
  CHECK(dangling_pointers(b.cfg.state_dir).empty());

  // Again: nothing more to do, except the records, once their last change is 24 h old.
  const PurgeReport again = purge(b.cfg);
  CHECK(again.files() == 1);  // take-20240101-000000-8's result: its record is gone now, and it is 100 h old
  for (const char* id : {"take-20240101-000000-3", "take-20240101-000000-6", "take-20240101-000000-7"}) age(b.record(id), 25);
  age(b.record("take-20240101-000000-2"), 25);  // its result is still there: the record stays
  const PurgeReport records = purge(b.cfg);
  CHECK(records.records == 3);
  CHECK(records.files() == 3);
  CHECK_FALSE(exists(b.record("take-20240101-000000-3")));
  CHECK(exists(b.record("take-20240101-000000-2")));
  CHECK(exists(b.record("take-20240101-000000-5")));

  // keep_results_h = inf keeps results for ever; keep_takes_h = 0 takes none.
  const std::string dir2 = test::fresh_dir("purge-inf");
  const Booth k = booth_at(dir2, 0, INFINITY);
  add_job(k, "take-20240101-000000-1", Job::State::Done, true, false, true, 1e5);
  const PurgeReport kr = purge(k.cfg);
  CHECK(kr.takes == 1);
  CHECK(kr.results == 0);
  CHECK(exists(k.result("take-20240101-000000-1")));
}

TEST_CASE("retention: forget_take and forget_result rewrite the record before the files go", "[daemon][privacy]") {
  const std::string dir = test::fresh_dir("forget");
  const Booth b = booth_at(dir, 0, 24);
  Job j = add_job(b, "take-20240101-000000-1", Job::State::Done, true, true, true, 0);
  forget_take(b.cfg, j, "retention");
  CHECK(j.take.empty());
  CHECK(j.track.empty());
  CHECK_FALSE(exists(b.take(j.id)));
  CHECK_FALSE(exists(b.track(j.id)));
  CHECK(exists(b.result(j.id)));
  CHECK(load_job(b.record(j.id)).output == b.result(j.id));
  forget_result(b.cfg, j, "visitor");
  CHECK_FALSE(exists(b.result(j.id)));
  const Job saved = load_job(b.record(j.id));
  CHECK(saved.output.empty());
  CHECK(saved.deleted_why == "visitor");
  // A record that cannot be written: nothing is deleted (no pointer may dangle).
  Job k = add_job(b, "take-20240101-000000-2", Job::State::Done, true, false, true, 0);
  fs::permissions(b.jobs, fs::perms::owner_read | fs::perms::owner_exec);
  if (::access(b.jobs.c_str(), W_OK) != 0) {  // (root writes anyway)
    CHECK_THROWS(forget_take(b.cfg, k, "retention"));
    CHECK(exists(b.take(k.id)));
  }
  fs::permissions(b.jobs, fs::perms::owner_all);
}

TEST_CASE("faceboothd --purge: a SIGKILL mid-purge leaves no record pointing at a missing file, and resume still works",
          "[daemon][privacy][signals]") {
  const std::string dir = test::fresh_dir("purge-kill");
  const test::FixtureClips& clips = test::fixture_clips(320, 320, 90);
  const test::Booth tb = test::write_booth("purge-kill-booth", "file:" + clips.source + "?pace=fast", clips.prepared, "",
                                           "[replay]\naudio = \"none\"\n[privacy]\nkeep_takes_h = 1\nkeep_results_h = 24\n");
  const Config cfg = load_config(tb.config);
  Booth b;
  b.cfg = cfg;
  b.takes = cfg.state_dir + "/takes";
  b.jobs = cfg.state_dir + "/jobs";
  b.output = cfg.output_dir;
  fs::create_directories(b.takes);
  fs::create_directories(b.jobs);
  fs::create_directories(b.output);
  // 600 finished jobs past every limit, half of them also asked for by their visitors,
  // and one recorded job a restart must finish.
  constexpr int kJobs = 600;
  std::vector<std::string> ids;
  for (int i = 0; i < kJobs; ++i) {
    char id[64];
    std::snprintf(id, sizeof id, "take-20240101-%06d-1", i);
    ids.push_back(id);
    add_job(b, id, Job::State::Done, true, true, true, 30);
    if (i % 2) request_deletion(cfg.state_dir, id);
  }
  Job resume;
  resume.id = "take-20240102-000000-1";
  resume.state = Job::State::Recorded;
  resume.take = b.take(resume.id);
  resume.track = "";
  resume.target = clips.prepared;
  resume.output = b.result(resume.id);
  resume.mask = "face";
  resume.retime = "source";
  resume.audio = "none";
  resume.method = "seam";
  save_job(cfg.state_dir, resume);
  fs::copy_file(clips.source, resume.take);
  age(resume.take, 30);

  const std::string bin = std::string(FACEBOOTH_BIN_DIR) + "/faceboothd";
  const auto remaining = [&] {
    int n = 0;
    for (const auto& id : ids) n += exists(b.result(id)) + exists(b.take(id)) + exists(b.track(id));
    return n;
  };
  int killed_mid = 0;
  // Three kills: as soon as the first file is gone, then as soon as a third
  // and then two thirds of the jobs are done with.
  for (const int after : {0, kJobs / 3, 2 * kJobs / 3}) {
    const int before = remaining();
    const pid_t pid = spawn({bin, "-c", tb.config, "--purge"});
    const auto give_up = std::chrono::steady_clock::now() + 60s;
    while (std::chrono::steady_clock::now() < give_up && exists(b.result(ids[static_cast<size_t>(after)])) &&
           exists(b.take(ids[static_cast<size_t>(after)]))) {
      std::this_thread::sleep_for(50us);
    }
    ::kill(pid, SIGKILL);
    const int rc = wait_exit(pid);
    const int left = remaining();
    std::printf("[privacy] SIGKILL after job %d: %d of %d files left (rc %d)\n", after, left, before, rc);
    if (rc == -SIGKILL && left > 0 && left < before) ++killed_mid;
    INFO("after " << after);
    REQUIRE_NOTHROW(load_jobs(cfg.state_dir));  // every record readable: resume can read them
    CHECK(dangling_pointers(cfg.state_dir).empty());
    CHECK(exists(resume.take));  // the unfinished job's take is never touched
  }
  CHECK(killed_mid >= 1);  // at least one kill landed inside a purge
  // A whole purge afterwards finishes every deletion.
  const pid_t pid = spawn({bin, "-c", tb.config, "--purge"});
  CHECK(wait_exit(pid) == 0);
  CHECK(remaining() == 0);
  int markers = 0;
  for (const auto& e : fs::directory_iterator(b.jobs)) markers += e.path().extension() == ".delete";
  CHECK(markers == 0);
  for (size_t i = 1; i < ids.size(); i += 2) {
    const Job j = load_job(b.record(ids[i]));
    CHECK(j.deleted_why == "visitor");
  }
  // Resume: the recorded job is finished by the daemon's start.
  {
    Daemon d(cfg);
    std::atomic<bool> stop{true};
    CHECK(d.run(stop) == 0);
  }
  const Job done = load_job(b.record(resume.id));
  INFO(done.error);
  CHECK(done.state == Job::State::Done);
  CHECK(fs::file_size(b.result(resume.id)) > 1000);
  CHECK_FALSE(exists(resume.take));  // done now, and 30 h old (keep_takes_h = 1): the start's purge removed it
  CHECK(load_job(b.record(resume.id)).take.empty());
}

TEST_CASE("state lock: one faceboothd a state folder, and --purge refuses beside a running one", "[daemon][privacy]") {
  const std::string dir = test::fresh_dir("state-lock");
  {
    const StateLock first(dir);
    CHECK_THROWS_WITH(StateLock(dir), Catch::StartsWith(dir + ": in use by another faceboothd (pid " +
                                                         std::to_string(::getpid()) + ")"));
  }
  const StateLock again(dir);  // released with the first
  // faceboothd --purge on a state folder a daemon holds: refused, one line, exit 1, nothing deleted.
  const test::Booth tb = test::write_booth("state-lock-booth", "file:/x.mp4", "/t", "", "[privacy]\nkeep_results_h = 1\n");
  const Booth b = booth_at(tb.dir, 0, 1);  // the same folders as the config's
  add_job(b, "take-20240101-000000-1", Job::State::Done, false, false, true, 5);
  const StateLock daemon_running(tb.state);
  const std::string out = test::fresh_dir("state-lock-out") + "/stderr";
  int st = std::system(("'" + std::string(FACEBOOTH_BIN_DIR) + "/faceboothd' -c " + tb.config + " --purge 2>" + out).c_str());
  CHECK(WEXITSTATUS(st) == 1);
  CHECK(test::read_text(out) == "faceboothd: " + tb.state + ": in use by another faceboothd (pid " +
                                    std::to_string(::getpid()) + ")\n");
  CHECK(exists(b.result("take-20240101-000000-1")));
}

TEST_CASE("faceboothd: a purge at start and every purge_every_min while idle", "[daemon][privacy]") {
  const test::Booth b = test::fixture_booth("purge-periodic", "", "[privacy]\nkeep_results_h = 1\npurge_every_min = 0.02\n");
  // A result from an earlier run, 2 h old, and its record.
  fs::create_directories(b.output);
  Job old;
  old.id = "take-20240101-000000-1";
  old.state = Job::State::Done;
  old.target = "/t";
  old.output = b.output + "/" + old.id + ".mp4";
  old.mask = "face";
  old.retime = "source";
  old.audio = "none";
  old.method = "seam";
  save_job(b.state, old);
  test::write_text(old.output, "an old visitor");
  age(old.output, 2);
  test::NotifySocket notify(test::fresh_dir("purge-periodic-notify") + "/n.sock");
  test::DaemonProcess d(b.config, b.log, notify.path());
  REQUIRE(notify.wait_for("READY=1", 120 * test::time_scale()));
  CHECK_FALSE(fs::exists(old.output));  // at start, before READY=1
  CHECK(load_job(job_path(b.state, old.id)).output.empty());
  // While idle: a file left by a crash (no record), 2 h old, goes within a few purges.
  const std::string orphan = b.output + "/take-20240101-000000-2.mp4";
  test::write_text(orphan, "an orphan");
  age(orphan, 2);
  test::wait_status(b.state, [&](const nlohmann::json&) { return !fs::exists(orphan); }, 20 * test::time_scale(), &d);
  CHECK_FALSE(fs::exists(orphan));
  const nlohmann::json s =
      test::wait_status(b.state, [](const nlohmann::json& j) { return j.value("purged_files", 0) >= 2; }, 5, &d);
  CHECK(s.value("purged_files", 0) >= 2);
  CHECK_FALSE(s.value("last_purge", "").empty());
  CHECK(d.terminate() == 0);
}
