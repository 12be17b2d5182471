#include "capture/socket_trigger.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <vector>

#include "capture/v4l2_device.h"  // errno_name
#include "pipeline/common/error.h"

namespace facebooth {

namespace {

// The SIGUSR1 handler's only state: where to write. See the header.
std::atomic<int> g_signal_pipe{-1};
struct sigaction g_previous_action;

void on_sigusr1(int) {
  const int saved = errno;
  const int fd = g_signal_pipe.load();
  if (fd >= 0) {
    timespec t{};
    ::clock_gettime(CLOCK_MONOTONIC, &t);
    const int64_t us = int64_t(t.tv_sec) * 1'000'000 + t.tv_nsec / 1000;
    [[maybe_unused]] const ssize_t n = ::write(fd, &us, sizeof us);
  }
  errno = saved;
}

constexpr mode_t kSocketMode = 0660;
// Clients connected at once; more are closed at once (each is a file
// descriptor the booth needs for its camera and files).
constexpr size_t kMaxClients = 16;

std::string trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return {};
  const size_t b = s.find_last_not_of(" \t\r");
  return s.substr(a, b - a + 1);
}

}  // namespace

SocketTrigger::SocketTrigger(SocketTriggerOptions options) : options_(std::move(options)) {
  const auto fail = [this](const std::string& problem) {
    if (listen_fd_ >= 0) ::close(listen_fd_);
    if (wake_fd_ >= 0) ::close(wake_fd_);
    throw Error(description(), problem);
  };
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (options_.path.empty()) fail("no socket path");
  if (options_.path.size() >= sizeof addr.sun_path) fail("path longer than " + std::to_string(sizeof addr.sun_path - 1));
  std::memcpy(addr.sun_path, options_.path.c_str(), options_.path.size() + 1);

  struct stat st{};
  if (::lstat(options_.path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) fail("exists and is not a socket");
    // A socket someone answers on belongs to a running program; a dead one
    // is left over from a crash and may go.
    const int probe = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const bool live = probe >= 0 && ::connect(probe, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
    if (probe >= 0) ::close(probe);
    if (live) fail("in use by another program");
    ::unlink(options_.path.c_str());
  }
  listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) fail("socket: " + errno_name(errno));
  // Race-free 0660: bind(2) gives the file the socket inode's mode less the
  // umask, so after this fchmod the file is never more permissive than 0660,
  // not even for the instant before the chmod below, whatever the umask.
  if (::fchmod(listen_fd_, kSocketMode) < 0) fail("fchmod: " + errno_name(errno));
  if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
    fail(errno == ENOENT ? "no such folder" : errno == EACCES ? "permission denied" : "bind: " + errno_name(errno));
  }
  // Only widens (a umask such as systemd's UMask=0027 takes group write away).
  if (::chmod(options_.path.c_str(), kSocketMode) < 0) {
    const int e = errno;
    ::unlink(options_.path.c_str());
    fail("chmod 0660: " + errno_name(e));
  }
  if (::listen(listen_fd_, 8) < 0) fail("listen: " + errno_name(errno));
  wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (wake_fd_ < 0) fail("eventfd: " + errno_name(errno));

  if (options_.sigusr1) {
    int p[2];
    if (::pipe2(p, O_NONBLOCK | O_CLOEXEC) < 0) fail("pipe: " + errno_name(errno));
    int expected = -1;
    if (!g_signal_pipe.compare_exchange_strong(expected, p[1])) {
      ::close(p[0]);
      ::close(p[1]);
      ::unlink(options_.path.c_str());
      fail("SIGUSR1 is already taken by another trigger");
    }
    signal_rd_ = p[0];
    struct sigaction sa{};
    sa.sa_handler = on_sigusr1;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;
    ::sigaction(SIGUSR1, &sa, &g_previous_action);
  }
  thread_ = std::thread([this] { listen_loop(); });
}

SocketTrigger::~SocketTrigger() {
  stop();
  thread_.join();
  if (signal_rd_ >= 0) {
    ::sigaction(SIGUSR1, &g_previous_action, nullptr);
    const int w = g_signal_pipe.exchange(-1);
    ::close(w);
    ::close(signal_rd_);
  }
  ::close(listen_fd_);
  ::close(wake_fd_);
  ::unlink(options_.path.c_str());
}

void SocketTrigger::stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopped_ = true;
  }
  cv_.notify_all();
  const uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = ::write(wake_fd_, &one, sizeof one);
}

int64_t SocketTrigger::bad_lines() const {
  std::lock_guard<std::mutex> lock(mu_);
  return bad_lines_;
}

void SocketTrigger::push(TriggerEvent::Kind kind, int64_t time_us) {
  last_time_us_ = std::max(last_time_us_, time_us);  // non-decreasing, as promised
  last_ = kind;
  events_.push_back({kind, last_time_us_});
  cv_.notify_all();
}

std::string SocketTrigger::command(const std::string& raw, int64_t now_us) {
  const std::string line = trim(raw);
  std::lock_guard<std::mutex> lock(mu_);
  if (line == "press") {
    push(TriggerEvent::Kind::Press, now_us);
  } else if (line == "release") {
    push(TriggerEvent::Kind::Release, now_us);
  } else if (line == "toggle") {
    push(last_ == TriggerEvent::Kind::Press ? TriggerEvent::Kind::Release : TriggerEvent::Kind::Press, now_us);
  } else if (line.empty()) {
    return {};
  } else {
    ++bad_lines_;
    return "error: unknown command '" + line.substr(0, 64) + "'\n";
  }
  return "ok\n";
}

void SocketTrigger::listen_loop() {
  struct Client {
    int fd;
    std::string pending;
  };
  std::vector<Client> clients;
  const auto fatal = [this](const std::string& problem) {
    std::lock_guard<std::mutex> lock(mu_);
    error_ = problem;
    cv_.notify_all();
  };
  while (true) {
    std::vector<pollfd> fds = {{wake_fd_, POLLIN, 0}, {listen_fd_, POLLIN, 0}, {signal_rd_, POLLIN, 0}};
    for (const Client& c : clients) fds.push_back({c.fd, POLLIN, 0});
    if (::poll(fds.data(), fds.size(), -1) < 0) {
      if (errno == EINTR) continue;  // SIGUSR1 itself lands here
      fatal("poll: " + errno_name(errno));
      break;
    }
    if (fds[0].revents) break;  // stop()
    if (fds[2].revents & POLLIN) {
      int64_t us;
      std::lock_guard<std::mutex> lock(mu_);
      while (::read(signal_rd_, &us, sizeof us) == sizeof us) push(TriggerEvent::Kind::Press, us);
    }
    for (size_t i = 0; i < clients.size(); ++i) {
      const short re = fds[3 + i].revents;
      if (!re) continue;
      char buf[512];
      const ssize_t n = ::read(clients[i].fd, buf, sizeof buf);
      if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
      if (n <= 0) {
        ::close(clients[i].fd);
        clients[i].fd = -1;
        continue;
      }
      const int64_t now = steady_now_us();
      std::string& p = clients[i].pending;
      p.append(buf, static_cast<size_t>(n));
      for (size_t nl; (nl = p.find('\n')) != std::string::npos; p.erase(0, nl + 1)) {
        const std::string reply = command(p.substr(0, nl), now);
        if (!reply.empty()) ::send(clients[i].fd, reply.data(), reply.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      }
      if (p.size() > 256) {
        const std::string reply = "error: line longer than 256 bytes\n";
        ::send(clients[i].fd, reply.data(), reply.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        p.clear();
        std::lock_guard<std::mutex> lock(mu_);
        ++bad_lines_;
      }
    }
    std::erase_if(clients, [](const Client& c) { return c.fd < 0; });
    if (fds[1].revents & (POLLERR | POLLHUP | POLLNVAL)) {
      fatal("listening socket failed");
      break;
    }
    if (fds[1].revents & POLLIN) {
      const int c = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (c >= 0 && clients.size() >= kMaxClients) {
        const std::string reply = "error: too many clients\n";
        ::send(c, reply.data(), reply.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        ::close(c);
      } else if (c >= 0) {
        clients.push_back({c, {}});
      } else if (errno != EAGAIN && errno != EINTR && errno != ECONNABORTED && errno != EMFILE) {
        fatal("accept: " + errno_name(errno));
        break;
      }
    }
  }
  for (const Client& c : clients) ::close(c.fd);
}

std::optional<TriggerEvent> SocketTrigger::wait(std::chrono::microseconds timeout) {
  std::unique_lock<std::mutex> lock(mu_);
  cv_.wait_for(lock, timeout, [this] { return stopped_ || !events_.empty() || !error_.empty(); });
  if (stopped_) return std::nullopt;
  if (!events_.empty()) {
    const TriggerEvent e = events_.front();
    events_.pop_front();
    return e;
  }
  if (!error_.empty()) throw Error(description(), error_);
  return std::nullopt;
}

}  // namespace facebooth
