// faceboothd end to end: the real binary, a fake camera playing a generated
// fixture clip in real time, a scripted button, a prepared target.
#include <catch2/catch.hpp>

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <filesystem>

#include "firmware-app/daemon/job.h"
#include "pipeline/media/media.h"
#include "tests/daemon/booth.h"
#include "tests/daemon/daemon_test_util.h"

using namespace facebooth;
using namespace facebooth::test;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

std::vector<std::string> history(const json& s) {
  std::vector<std::string> out;
  for (const auto& h : s["history"]) out.push_back(h["state"]);
  return out;
}

// `want` appears in `seen` in order (other states may sit between).
bool in_order(const std::vector<std::string>& seen, const std::vector<std::string>& want) {
  size_t k = 0;
  for (const auto& s : seen) {
    if (k < want.size() && s == want[k]) ++k;
  }
  return k == want.size();
}

std::string log_of(const Booth& b) { return read_text(b.log); }

}  // namespace

TEST_CASE("faceboothd: a press records a take and composites it (dubbing: the take's sound)", "[daemon][run]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const int port = free_port();
  const Booth b = write_booth("dub", "file:" + clips.source + "?pace=real", clips.prepared, "0.2 press\n",
                              "[replay]\naudio = \"source\"\n[audio]\ncapture = \"test:440\"\n[status]\nlisten = \"127.0.0.1:" +
                                  std::to_string(port) + "\"\n[privacy]\nkeep_takes_h = 24\n");  // the take is looked at below
  DaemonProcess d(b.config, b.log);
  const json s = wait_first_take(b.state, 180, &d);
  INFO(log_of(b));
  REQUIRE(s["takes_done"] == 1);
  CHECK(s["takes_failed"] == 0);
  CHECK(in_order(history(s), {"idle", "recording", "processing", "idle"}));
  const std::string out = s["last_result"];
  CHECK(fs::path(out).parent_path() == fs::path(b.output));
  CHECK(fs::path(out).filename().string().rfind("take-", 0) == 0);

  const VideoInfo v = probe(out);
  CHECK(v.frame_count == clips.frames);  // the target's frame count
  CHECK(v.fps == Approx(clips.fps).margin(0.01));
  CHECK(v.width == 320);
  CHECK(v.height == 320);
  REQUIRE(v.audio.has_value());  // the take's recorded sound
  CHECK(v.audio->duration_s == Approx(clips.frames / clips.fps).margin(0.15));

  // The take (with its sound) and its track stay in the state folder; the job is done.
  const auto jobs = daemon::load_jobs(b.state);
  REQUIRE(jobs.size() == 1);
  const daemon::Job& job = jobs[0];
  CHECK(job.state == daemon::Job::State::Done);
  CHECK(job.output == out);
  CHECK(job.frames == clips.frames);
  CHECK(job.filled_frames == 0);
  const VideoInfo take = probe(job.take);
  CHECK(take.frame_count == clips.frames);
  CHECK(take.audio.has_value());
  CHECK(fs::exists(job.track));
  CHECK(job.processing_s > 0);
  CHECK_FALSE(job.streamed);  // the take's own sound: replayed whole after the take
  // Its quality report (pipeline/quality) is in the record.
  INFO("quality: " << job.quality.dump());
  REQUIRE(job.quality.is_object());
  CHECK_FALSE(job.quality.contains("error"));
  CHECK(job.quality.at("frames") == clips.frames);
  CHECK(job.quality.at("uncovered").at("total").is_number());
  CHECK(job.quality.at("psnr_background").at("pooled").is_number());
  CHECK(job.quality.at("identity").contains("available"));

  // The same status over HTTP.
  const std::string http = http_get_tcp(port, "GET /status HTTP/1.0\r\n\r\n");
  REQUIRE(http.rfind("HTTP/1.1 200 OK", 0) == 0);  // cpp-httplib answers HTTP/1.1, Connection: close
  const json hs = json::parse(http.substr(http.find("\r\n\r\n") + 4));
  CHECK(hs["state"] == "idle");
  CHECK(hs["last_result"] == out);
  CHECK(d.terminate() == 0);
  CHECK(json::parse(read_text(b.state + "/status.json"))["state"] == "stopped");
}

TEST_CASE("faceboothd: with replay.stream on the take is composited while it records", "[daemon][run]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const Booth b = write_booth("stream", "file:" + clips.source + "?pace=real", clips.prepared, "0.2 press\n",
                              "[replay]\naudio = \"none\"\nstream = \"on\"\n[privacy]\nkeep_takes_h = 24\n");
  DaemonProcess d(b.config, b.log);
  const json s = wait_first_take(b.state, 180, &d);
  INFO(log_of(b));
  REQUIRE(s["takes_done"] == 1);
  const auto jobs = daemon::load_jobs(b.state);
  REQUIRE(jobs.size() == 1);
  const daemon::Job& job = jobs[0];
  CHECK(job.state == daemon::Job::State::Done);
  CHECK(job.streamed);
  const VideoInfo v = probe(job.output);
  CHECK(v.frame_count == clips.frames);  // the target's frame count
  CHECK(v.fps == Approx(clips.fps).margin(0.01));
  CHECK(log_of(b).find("streamed, ") != std::string::npos);
  // The quality report is made from the take on disk, as after a whole-clip replay.
  REQUIRE(job.quality.is_object());
  CHECK_FALSE(job.quality.contains("error"));
  CHECK(job.quality.at("frames") == clips.frames);
  CHECK(d.terminate() == 0);
}

TEST_CASE("faceboothd: SIGKILL during processing, the restart finishes the job", "[daemon][run]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const Booth b = fixture_booth("kill", "0.2 press\n");
  std::string job_id;
  {
    DaemonProcess d(b.config, b.log);
    const json s = wait_status(b.state, [](const json& j) { return j["state"] == "processing"; }, 120, &d);
    INFO(log_of(b));
    REQUIRE(s["state"] == "processing");
    job_id = s["take"];
    d.kill_hard();
  }
  const daemon::Job killed = daemon::load_job(daemon::job_path(b.state, job_id));
  CHECK(killed.state == daemon::Job::State::Processing);
  CHECK_FALSE(fs::exists(killed.output));
  CHECK(probe(killed.take).frame_count == clips.frames);  // the take was on disk before processing

  write_text(b.script, "");  // nobody presses this time
  DaemonProcess again(b.config, b.log);
  const json s = wait_status(b.state, [](const json& j) { return j["takes_done"] == 1 && j["state"] == "idle"; },
                             180, &again);
  INFO(log_of(b));
  REQUIRE(s["takes_done"] == 1);
  CHECK(s["last_result"] == killed.output);
  const daemon::Job done = daemon::load_job(daemon::job_path(b.state, job_id));
  CHECK(done.state == daemon::Job::State::Done);
  const VideoInfo v = probe(done.output);
  CHECK(v.frame_count == clips.frames);
  CHECK_FALSE(v.audio.has_value());  // audio = "none"
  CHECK(log_of(b).find("finishing " + job_id) != std::string::npos);
  int temporaries = 0;
  for (const auto& e : fs::directory_iterator(b.output)) temporaries += e.path().filename().string()[0] == '.';
  CHECK(temporaries == 0);
  CHECK(again.terminate() == 0);
}

TEST_CASE("faceboothd: a camera unplugged mid-take gives a failed take and a return to idle", "[daemon][run]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const Booth b = write_booth("unplug", "file:" + clips.source + "?pace=real&disconnect=20", clips.prepared,
                              "0.2 press\n", "[replay]\naudio = \"none\"\n[privacy]\nkeep_takes_h = 24\n");
  DaemonProcess d(b.config, b.log);
  const json s = wait_status(b.state, [](const json& j) { return j["takes_failed"] == 1 && j["state"] == "idle"; },
                             60, &d);
  INFO(log_of(b));
  REQUIRE(s["takes_failed"] == 1);
  CHECK(s["takes_done"] == 0);
  CHECK(in_order(history(s), {"idle", "recording", "error", "idle"}));
  CHECK(std::string(s["last_error"]).find("camera failed: fake:") != std::string::npos);
  CHECK(std::string(s["last_error"]).find("disconnected after 20 frames") != std::string::npos);
  const auto jobs = daemon::load_jobs(b.state);
  REQUIRE(jobs.size() == 1);
  CHECK(jobs[0].state == daemon::Job::State::Failed);
  CHECK(jobs[0].error.find("disconnected after 20 frames") != std::string::npos);
  CHECK(jobs[0].frames == 20);
  CHECK(probe(jobs[0].take).frame_count == 20);  // the failed take is kept
  CHECK_FALSE(fs::exists(jobs[0].output));
  CHECK(d.terminate() == 0);
}

TEST_CASE("faceboothd: bad config and missing target are one-line errors, exit 1", "[daemon][run]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const Booth bad = write_booth("badcfg", "file:" + clips.source, clips.prepared, "", "[take]\nlenght_s = 3\n");
  DaemonProcess d(bad.config, bad.log);
  CHECK(d.wait_exit(10));  // exited by itself
  const std::string log = log_of(bad);
  CHECK(log.find("faceboothd: " + bad.config + ":") != std::string::npos);
  CHECK(log.find("take.lenght_s: unknown key") != std::string::npos);

  const Booth nt = write_booth("notarget", "file:" + clips.source, clips.target, "", "");
  DaemonProcess d2(nt.config, nt.log);
  CHECK(d2.wait_exit(10));
  CHECK(log_of(nt).find("not a prepared target") != std::string::npos);
}
