#pragma once
// Helpers for the faceboothd tests: folders, files, HTTP clients, fixture
// clips, and the real faceboothd binary as a child process.
#include <sys/types.h>

#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace facebooth::test {

// How much longer than usual the tests wait for the daemon: the number in
// FACEBOOTH_TEST_TIME_SCALE (>= 1; scripts/sanitize sets it, since the
// sanitized builds run several times slower), else 1. Every wait below
// (wait_status, NotifySocket::wait_for, DaemonProcess::terminate and
// wait_exit) is scaled by it; what the tests check is not. A value that is
// not a number >= 1 throws, naming the variable.
double time_scale();

std::string fresh_dir(const std::string& name);  // empty folder under the test temp dir
std::string read_text(const std::string& path);
void write_text(const std::string& path, const std::string& text);
std::string http_get_tcp(int port, const std::string& request);
std::string http_get_unix(const std::string& path, const std::string& request);

// Generated fixture clips (facebooth-fixture's pair: one face, two head
// motions), written once per process under the temp dir: source.mp4 (the
// "camera") and target.mp4, plus the target prepared with prepare_target().
struct FixtureClips {
  std::string source, target, prepared;
  int frames = 0;
  double fps = 0;
};
const FixtureClips& fixture_clips(int width, int height, int frames);

// A systemd notification socket (what sd_notify(3) writes to through
// NOTIFY_SOCKET): an AF_UNIX datagram socket bound at `path` (<= 107 bytes),
// read all the time by a thread of its own — a sender blocks when a datagram
// socket's queue is full, so a socket nobody reads would stall the daemon —
// and removed with the object. Keeps every message received, in order.
class NotifySocket {
 public:
  explicit NotifySocket(const std::string& path);
  ~NotifySocket();
  NotifySocket(const NotifySocket&) = delete;
  NotifySocket& operator=(const NotifySocket&) = delete;
  const std::string& path() const { return path_; }
  // Until a message has a line starting with `line` (one received before
  // counts) or timeout_s passes; true if one has.
  bool wait_for(const std::string& line, double timeout_s);
  bool has(const std::string& line) const;  // a line starting so, received so far
  std::vector<std::string> received() const;

 private:
  bool has_locked(const std::string& line) const;
  std::string path_;
  int fd_ = -1;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::string> received_;
  std::atomic<bool> quit_{false};
  std::thread reader_;
};

// faceboothd -c <config>, stderr to <log>. The child gets the test's
// environment without systemd's NOTIFY_SOCKET/WATCHDOG_* (a test run from a
// service must not notify that service), plus NOTIFY_SOCKET=<notify_socket>
// when one is given.
class DaemonProcess {
 public:
  DaemonProcess(const std::string& config, const std::string& log, const std::string& notify_socket = "");
  ~DaemonProcess();  // SIGTERM, then SIGKILL after 10 s
  pid_t pid() const { return pid_; }
  void kill_hard();           // SIGKILL and reap
  int terminate(double timeout_s = 10);  // SIGTERM, wait up to timeout_s (then SIGKILL: -2); exit status
  bool wait_exit(double timeout_s);     // until it exits by itself or timeout_s passes; true if it has
  bool running();
 private:
  pid_t pid_ = -1;
};

// Polls <state>/status.json (every 20 ms) until pred(status) or timeout;
// returns the last status read (null if none could be read).
nlohmann::json wait_status(const std::string& state_dir, const std::function<bool(const nlohmann::json&)>& pred,
                           double timeout_s, DaemonProcess* process = nullptr);
// wait_status() until the first take has ended (done or failed) and the daemon is idle again.
nlohmann::json wait_first_take(const std::string& state_dir, double timeout_s, DaemonProcess* process = nullptr);

}  // namespace facebooth::test
