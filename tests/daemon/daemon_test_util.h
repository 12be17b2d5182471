#pragma once
// Helpers for the faceboothd tests: folders, files, HTTP clients, fixture
// clips, and the real faceboothd binary as a child process.
#include <sys/types.h>

#include <functional>
#include <string>

#include <nlohmann/json.hpp>

namespace facebooth::test {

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

// faceboothd -c <config>, stderr to <log>.
class DaemonProcess {
 public:
  DaemonProcess(const std::string& config, const std::string& log);
  ~DaemonProcess();  // SIGTERM, then SIGKILL after 10 s
  pid_t pid() const { return pid_; }
  void kill_hard();           // SIGKILL and reap
  int terminate(double timeout_s = 10);  // SIGTERM, wait up to timeout_s (then SIGKILL: -2); exit status
  bool running();
 private:
  pid_t pid_ = -1;
};

// Polls <state>/status.json (every 20 ms) until pred(status) or timeout;
// returns the last status read (null if none could be read).
nlohmann::json wait_status(const std::string& state_dir, const std::function<bool(const nlohmann::json&)>& pred,
                           double timeout_s, DaemonProcess* process = nullptr);

}  // namespace facebooth::test
