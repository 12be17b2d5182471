#include "tests/daemon/daemon_test_util.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <poll.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <thread>
#include <tuple>

#include "fixtures/fixtures.h"
#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/model/model.h"
#include "pipeline/replay/replay.h"

extern char** environ;

namespace facebooth::test {

namespace fs = std::filesystem;

double time_scale() {
  static const double scale = [] {
    const char* v = std::getenv("FACEBOOTH_TEST_TIME_SCALE");
    if (!v || !*v) return 1.0;
    char* end = nullptr;
    const double x = std::strtod(v, &end);
    if (*end != '\0' || !std::isfinite(x) || x < 1)
      throw Error("FACEBOOTH_TEST_TIME_SCALE", std::string("'") + v + "' is not a number >= 1");
    return x;
  }();
  return scale;
}

std::string fresh_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("facebooth-test-daemon-" + std::to_string(getpid())) / name;
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_text(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

namespace {
std::string exchange(int fd, const std::string& request) {
  std::string out;
  if (::send(fd, request.data(), request.size(), MSG_NOSIGNAL) < 0) return out;
  char buf[4096];
  ssize_t n;
  while ((n = ::recv(fd, buf, sizeof buf, 0)) > 0) out.append(buf, static_cast<size_t>(n));
  ::close(fd);
  return out;
}
}  // namespace

std::string http_get_tcp(int port, const std::string& request) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return "";
  }
  return exchange(fd, request);
}

std::string http_get_unix(const std::string& path, const std::string& request) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return "";
  }
  return exchange(fd, request);
}

const FixtureClips& fixture_clips(int width, int height, int frames) {
  static std::map<std::tuple<int, int, int>, std::unique_ptr<FixtureClips>> cache;
  auto& slot = cache[{width, height, frames}];
  if (slot) return *slot;
  auto c = std::make_unique<FixtureClips>();
  const std::string dir = fresh_dir("clips-" + std::to_string(width) + "x" + std::to_string(height) + "-" +
                                    std::to_string(frames));
  LandmarkDetector detector(FACEBOOTH_DLIB_LANDMARKS);
  fixtures::FixtureSpec spec;
  spec.width = width;
  spec.height = height;
  spec.frames = frames;
  spec.fps = 30;
  spec.photo = std::string(FACEBOOTH_CACHE_DIR) + "/photos/astronaut.png";
  const double T = (frames - 1) / spec.fps;
  const fixtures::Pair pair = fixtures::generate_pair(spec, 0.1 * T, detector);
  const auto write = [&](const fixtures::Sequence& q, const std::string& path) {
    VideoWriterOptions o;
    o.fps = spec.fps;
    VideoWriter w(path, width, height, o);
    for (const auto& img : q.images) w.write(img);
    w.finish();
  };
  c->source = dir + "/source.mp4";
  c->target = dir + "/target.mp4";
  c->prepared = dir + "/prepared";
  write(pair.source, c->source);
  write(pair.target, c->target);
  const FaceModel model = FaceModel::load(FaceModel::default_path());
  prepare_target(c->target, c->prepared, model, detector);
  c->frames = frames;
  c->fps = spec.fps;
  slot = std::move(c);
  return *slot;
}

NotifySocket::NotifySocket(const std::string& path) : path_(path) {
  sockaddr_un a{};
  if (path.size() >= sizeof a.sun_path) throw Error(path, "notify socket path too long");
  ::unlink(path.c_str());
  fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
  if (fd_ < 0 || ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    const std::string why = std::strerror(errno);
    if (fd_ >= 0) ::close(fd_);
    throw Error(path, "cannot bind a notify socket: " + why);
  }
  reader_ = std::thread([this] {
    while (!quit_.load()) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      char buf[4096];
      const ssize_t n = ::recv(fd_, buf, sizeof buf, MSG_DONTWAIT);
      if (n <= 0) continue;
      {
        std::lock_guard lock(mu_);
        received_.emplace_back(buf, static_cast<size_t>(n));
      }
      cv_.notify_all();
    }
  });
}

NotifySocket::~NotifySocket() {
  quit_.store(true);
  reader_.join();
  ::close(fd_);
  ::unlink(path_.c_str());
}

bool NotifySocket::has_locked(const std::string& line) const {
  for (const std::string& m : received_) {
    std::istringstream ss(m);
    std::string l;
    while (std::getline(ss, l))
      if (l.rfind(line, 0) == 0) return true;
  }
  return false;
}

bool NotifySocket::has(const std::string& line) const {
  std::lock_guard lock(mu_);
  return has_locked(line);
}

std::vector<std::string> NotifySocket::received() const {
  std::lock_guard lock(mu_);
  return received_;
}

bool NotifySocket::wait_for(const std::string& line, double timeout_s) {
  std::unique_lock lock(mu_);
  return cv_.wait_for(lock, std::chrono::duration<double>(timeout_s * time_scale()),
                      [&] { return has_locked(line); });
}

DaemonProcess::DaemonProcess(const std::string& config, const std::string& log, const std::string& notify_socket) {
  const std::string bin = std::string(FACEBOOTH_BIN_DIR) + "/faceboothd";
  std::vector<std::string> env;
  for (char** e = environ; *e; ++e) {
    const std::string v = *e;
    if (v.rfind("NOTIFY_SOCKET=", 0) == 0 || v.rfind("WATCHDOG_USEC=", 0) == 0 || v.rfind("WATCHDOG_PID=", 0) == 0)
      continue;
    env.push_back(v);
  }
  if (!notify_socket.empty()) env.push_back("NOTIFY_SOCKET=" + notify_socket);
  std::vector<char*> envp;
  for (std::string& v : env) envp.push_back(v.data());
  envp.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 2, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  std::string c = config;
  char* argv[] = {const_cast<char*>(bin.c_str()), const_cast<char*>("-c"), c.data(), nullptr};
  const int rc = posix_spawn(&pid_, bin.c_str(), &fa, nullptr, argv, envp.data());
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw Error(bin, std::string("cannot start: ") + std::strerror(rc));
}

bool DaemonProcess::running() {
  if (pid_ <= 0) return false;
  int st = 0;
  if (::waitpid(pid_, &st, WNOHANG) == pid_) {
    pid_ = -1;
    return false;
  }
  return true;
}

void DaemonProcess::kill_hard() {
  if (pid_ <= 0) return;
  ::kill(pid_, SIGKILL);
  int st = 0;
  ::waitpid(pid_, &st, 0);
  pid_ = -1;
}

bool DaemonProcess::wait_exit(double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s * time_scale());
  while (running()) {
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

int DaemonProcess::terminate(double timeout_s) {
  if (pid_ <= 0) return -1;
  ::kill(pid_, SIGTERM);
  for (int i = 0; i < static_cast<int>(timeout_s * time_scale() * 100); ++i) {
    int st = 0;
    if (::waitpid(pid_, &st, WNOHANG) == pid_) {
      pid_ = -1;
      return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  kill_hard();
  return -2;
}

DaemonProcess::~DaemonProcess() {
  if (pid_ > 0) terminate();
}

nlohmann::json wait_status(const std::string& state_dir, const std::function<bool(const nlohmann::json&)>& pred,
                           double timeout_s, DaemonProcess* process) {
  nlohmann::json last;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s * time_scale());
  while (std::chrono::steady_clock::now() < end) {
    const std::string text = read_text(state_dir + "/status.json");
    if (!text.empty()) {
      try {
        last = nlohmann::json::parse(text);
        if (pred(last)) return last;
      } catch (const nlohmann::json::exception&) {
        // Never half a file (atomic writes); a parse error would be a bug the test then reports.
        throw;
      }
    }
    if (process && !process->running()) return last;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return last;
}

nlohmann::json wait_first_take(const std::string& state_dir, double timeout_s, DaemonProcess* process) {
  return wait_status(
      state_dir,
      [](const nlohmann::json& j) { return (j["takes_done"] == 1 || j["takes_failed"] == 1) && j["state"] == "idle"; },
      timeout_s, process);
}

}  // namespace facebooth::test
