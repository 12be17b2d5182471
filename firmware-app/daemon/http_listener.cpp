// faceboothd's listening sockets: admission, head reading, workers (http_listener.h).
#include "firmware-app/daemon/http_listener.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "pipeline/common/error.h"

namespace facebooth::daemon {

namespace {

using Clock = std::chrono::steady_clock;

Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

[[noreturn]] void bind_failed(const std::string& subject, int fd) {
  const std::string why = errno ? std::strerror(errno) : "unknown error";
  if (fd >= 0) ::close(fd);
  throw Error(subject, "cannot bind (" + why + ")");
}

// The replies the listener writes itself, to a connection whose request was
// not (or not wholly) read: there is no request for the parser to answer.
constexpr char kBusy[] =
    "HTTP/1.1 503 Service Unavailable\r\nContent-Type: text/plain\r\nContent-Length: 21\r\n"
    "Retry-After: 1\r\nConnection: close\r\nCache-Control: no-store\r\n\r\ntoo many connections\n";
constexpr char kSlow[] =
    "HTTP/1.1 408 Request Timeout\r\nContent-Type: text/plain\r\nContent-Length: 23\r\n"
    "Connection: close\r\nCache-Control: no-store\r\n\r\nrequest took too long.\n";

constexpr size_t kLingerBytes = 64 * 1024;
constexpr double kLingerS = 1;

std::string peer_of(const sockaddr_storage& a) {
  char text[INET6_ADDRSTRLEN] = "";
  if (a.ss_family == AF_INET) {
    ::inet_ntop(AF_INET, &reinterpret_cast<const sockaddr_in&>(a).sin_addr, text, sizeof text);
    return text;
  }
  if (a.ss_family == AF_INET6) {
    ::inet_ntop(AF_INET6, &reinterpret_cast<const sockaddr_in6&>(a).sin6_addr, text, sizeof text);
    return text;
  }
  return "unix";
}

int poll_ms(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return static_cast<int>(std::clamp<int64_t>(left, 0, 1000));
}

}  // namespace

int listen_tcp(const std::string& host, int port, const std::string& subject) {
  errno = 0;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  if (::inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1) throw Error(subject, "'" + host + "' is not an IPv4 address");
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) bind_failed(subject, fd);
  const int one = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(fd, 128) != 0) bind_failed(subject, fd);
  return fd;
}

int listen_unix(const std::string& path, mode_t mode, const std::string& subject) {
  errno = 0;
  sockaddr_un a{};
  if (path.size() >= sizeof a.sun_path) throw Error(subject, "socket path too long");
  a.sun_family = AF_UNIX;
  std::memcpy(a.sun_path, path.c_str(), path.size() + 1);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) bind_failed(subject, fd);
  ::fchmod(fd, mode);  // the socket inode's mode becomes the file's (less the umask)
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(fd, 128) != 0) bind_failed(subject, fd);
  // Widen only: the umask may have taken some of `mode` away (UMask=0027).
  if (::chmod(path.c_str(), mode) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    ::unlink(path.c_str());
    throw Error(subject, "cannot set the socket's mode (" + why + ")");
  }
  return fd;
}

int bound_port(int fd) {
  sockaddr_in a{};
  socklen_t n = sizeof a;
  if (::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n) != 0 || a.sin_family != AF_INET) return 0;
  return ntohs(a.sin_port);
}

// ---------------------------------------------------------------- connection

HttpConnection::HttpConnection(int fd, std::string head, std::string peer, const HttpLimits& limits)
    : fd_(fd),
      head_(std::move(head)),
      peer_(std::move(peer)),
      max_bytes_(limits.max_head_bytes),
      read_deadline_(Clock::now() + seconds(limits.body_s)),
      reply_deadline_(Clock::now() + seconds(limits.reply_s)),
      write_time_(seconds(limits.write_s)) {}

void HttpConnection::unlimited_reply() { reply_deadline_ = Clock::time_point::max(); }

bool HttpConnection::wait(short events, Clock::time_point deadline) const {
  while (true) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) return false;
    pollfd p{fd_, events, 0};
    const int r = ::poll(&p, 1, static_cast<int>(std::min<int64_t>(left, 60'000)));
    if (r < 0 && errno == EINTR) continue;
    if (r == 0) continue;  // the loop's own deadline decides
    return r > 0 && (p.revents & (events | POLLHUP | POLLERR)) != 0;
  }
}

HttpConnection::Clock::time_point HttpConnection::write_deadline() const {
  const auto each = Clock::now() + write_time_;
  return std::min(each, reply_deadline_);
}

bool HttpConnection::is_readable() const { return head_pos_ < head_.size() || wait(POLLIN, read_deadline_); }

bool HttpConnection::is_writable() const { return wait(POLLOUT, write_deadline()); }

ssize_t HttpConnection::read(char* ptr, size_t size) {
  if (head_pos_ < head_.size()) {
    const size_t n = std::min(size, head_.size() - head_pos_);
    std::memcpy(ptr, head_.data() + head_pos_, n);
    head_pos_ += n;
    read_ += n;
    return static_cast<ssize_t>(n);
  }
  while (true) {
    if (read_ >= max_bytes_ || !wait(POLLIN, read_deadline_)) return -1;
    const ssize_t n = ::recv(fd_, ptr, std::min(size, max_bytes_ - read_), 0);
    if (n < 0 && (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK)) continue;
    if (n > 0) read_ += static_cast<size_t>(n);
    return n;
  }
}

ssize_t HttpConnection::write(const char* ptr, size_t size) {
  while (true) {
    if (!wait(POLLOUT, write_deadline())) return -1;
    const ssize_t n = ::send(fd_, ptr, size, MSG_NOSIGNAL);
    if (n < 0 && (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK)) continue;
    return n;
  }
}

void HttpConnection::get_remote_ip_and_port(std::string& ip, int& port) const {
  ip = peer_;
  port = 0;
}

void HttpConnection::get_local_ip_and_port(std::string& ip, int& port) const {
  ip.clear();
  port = 0;
}

// ---------------------------------------------------------------- listener

HttpListener::HttpListener(int listen_fd, HttpLimits limits, Serve serve)
    : listen_fd_(listen_fd), limits_(limits), serve_(std::move(serve)) {
  if (::pipe2(wake_, O_CLOEXEC | O_NONBLOCK) != 0) {
    ::close(listen_fd_);
    throw Error("http listener", std::string("cannot make a pipe (") + std::strerror(errno) + ")");
  }
  for (int i = 0; i < limits_.workers; ++i) workers_.emplace_back([this] { work(); });
  gate_ = std::thread([this] { gate(); });
}

HttpListener::~HttpListener() {
  stop();
  ::close(wake_[0]);
  ::close(wake_[1]);
}

void HttpListener::wake() {
  const char c = 1;
  [[maybe_unused]] const ssize_t n = ::write(wake_[1], &c, 1);
}

void HttpListener::stop() {
  {
    std::lock_guard lock(mu_);
    if (quit_ && !gate_.joinable()) return;
    quit_ = true;
  }
  cv_.notify_all();
  wake();
  if (gate_.joinable()) gate_.join();
  for (auto& w : workers_) w.join();
  workers_.clear();
  // Replies finished after the gate left: closed here.
  for (const Pending& p : served_) ::close(p.fd);
  served_.clear();
}

void HttpListener::close_counted(int fd, const std::string& peer) {
  ::close(fd);
  std::lock_guard lock(mu_);
  --open_;
  if (--per_peer_[peer] <= 0) per_peer_.erase(peer);
}

void HttpListener::refuse(int fd, const std::string& peer, const char* reply) {
  // Read what is there first: closing with unread bytes resets the connection,
  // which can destroy the reply before the client reads it.
  char sink[4096];
  for (int i = 0; i < 4 && ::recv(fd, sink, sizeof sink, MSG_DONTWAIT) > 0; ++i) {
  }
  [[maybe_unused]] const ssize_t n = ::send(fd, reply, std::strlen(reply), MSG_NOSIGNAL | MSG_DONTWAIT);
  ::shutdown(fd, SHUT_WR);
  if (peer.empty()) {
    ::close(fd);  // never counted
  } else {
    close_counted(fd, peer);
  }
}

void HttpListener::accept_all(Clock::time_point now) {
  for (int i = 0; i < 64; ++i) {
    sockaddr_storage a{};
    socklen_t n = sizeof a;
    const int fd = ::accept4(listen_fd_, reinterpret_cast<sockaddr*>(&a), &n, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno == EINTR || errno == ECONNABORTED) continue;
      // Out of file descriptors: the pending connection stays queued; try again shortly.
      if (errno == EMFILE || errno == ENFILE || errno == ENOBUFS || errno == ENOMEM)
        accept_paused_until_ = now + std::chrono::milliseconds(100);
      return;
    }
    const std::string peer = peer_of(a);
    bool admitted = false;
    {
      std::lock_guard lock(mu_);
      auto& mine = per_peer_[peer];
      if (open_ < limits_.max_connections && mine < limits_.max_per_peer) {
        ++open_;
        ++mine;
        admitted = true;
      } else if (mine == 0) {
        per_peer_.erase(peer);
      }
    }
    if (!admitted) {
      refuse(fd, "", kBusy);
      continue;
    }
    pending_.push_back(Pending{fd, peer, now, false, false, {}, 0});
  }
}

bool HttpListener::read_head(Pending& p) {
  char buf[4096];
  if (p.lingering) {  // served: wait for the client to close, reading what it still sends
    while (true) {
      const ssize_t n = ::recv(p.fd, buf, sizeof buf, MSG_DONTWAIT);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return true;
      if (n > 0 && (p.drained += static_cast<size_t>(n)) < kLingerBytes) continue;
      close_counted(p.fd, p.peer);
      return false;
    }
  }
  while (p.head.size() < limits_.max_head_bytes) {
    const size_t want = std::min(sizeof buf, limits_.max_head_bytes - p.head.size());
    const ssize_t n = ::recv(p.fd, buf, want, MSG_DONTWAIT);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return true;
    if (n <= 0) {  // the client closed (or failed): what it sent is answered, nothing is not
      if (n == 0 && !p.head.empty()) break;
      close_counted(p.fd, p.peer);
      return false;
    }
    const size_t from = p.head.size() >= 3 ? p.head.size() - 3 : 0;
    p.head.append(buf, static_cast<size_t>(n));
    if (!p.line && p.head.find('\n', from) != std::string::npos) p.line = true;
    if (p.head.find("\r\n\r\n", from) != std::string::npos || p.head.find("\n\n", from) != std::string::npos) break;
  }
  // A whole head (or as much as may be read): to a worker.
  {
    std::lock_guard lock(mu_);
    if (static_cast<int>(ready_.size()) < limits_.max_waiting) {
      ready_.push_back(Ready{p.fd, p.peer, std::move(p.head)});
      cv_.notify_one();
      return false;
    }
  }
  refuse(p.fd, p.peer, kBusy);
  return false;
}

void HttpListener::gate() {
  std::vector<pollfd> fds;
  while (true) {
    {
      std::lock_guard lock(mu_);
      if (quit_) break;
      for (Pending& p : served_) pending_.push_back(std::move(p));
      served_.clear();
    }
    const Clock::time_point now = Clock::now();
    // Deadlines: the request line, the head, a served connection's linger.
    Clock::time_point next = now + std::chrono::seconds(1);
    for (auto it = pending_.begin(); it != pending_.end();) {
      const Clock::time_point until =
          it->since + seconds(it->lingering ? kLingerS : it->line ? limits_.head_s : limits_.request_line_s);
      if (now >= until) {
        if (it->lingering) {
          close_counted(it->fd, it->peer);
        } else {
          refuse(it->fd, it->peer, kSlow);
        }
        it = pending_.erase(it);
        continue;
      }
      next = std::min(next, until);
      ++it;
    }
    fds.clear();
    fds.push_back({wake_[0], POLLIN, 0});
    const bool accepting = now >= accept_paused_until_;
    fds.push_back({accepting ? listen_fd_ : -1, POLLIN, 0});
    if (!accepting) next = std::min(next, accept_paused_until_);
    for (const Pending& p : pending_) fds.push_back({p.fd, POLLIN, 0});
    const int r = ::poll(fds.data(), fds.size(), poll_ms(next));
    if (r < 0 && errno != EINTR) break;
    if (r <= 0) continue;
    if (fds[0].revents) {
      char sink[64];
      while (::read(wake_[0], sink, sizeof sink) > 0) {
      }
    }
    // Connections first (their indexes are those of pending_ now), then new ones.
    std::vector<Pending> keep;
    keep.reserve(pending_.size());
    for (size_t i = 0; i < pending_.size(); ++i) {
      Pending& p = pending_[i];
      if (fds[i + 2].revents == 0 || read_head(p)) keep.push_back(std::move(p));
    }
    pending_ = std::move(keep);
    if (fds[1].revents) accept_all(Clock::now());
  }
  ::close(listen_fd_);
  for (const Pending& p : pending_) close_counted(p.fd, p.peer);
  pending_.clear();
}

void HttpListener::work() {
  while (true) {
    Ready r;
    {
      std::unique_lock lock(mu_);
      cv_.wait(lock, [&] { return quit_ || !ready_.empty(); });
      if (ready_.empty()) return;  // quit
      r = std::move(ready_.front());
      ready_.pop_front();
      if (quit_) {  // stopping: not served
        lock.unlock();
        close_counted(r.fd, r.peer);
        continue;
      }
    }
    {
      HttpConnection c(r.fd, std::move(r.head), r.peer, limits_);
      try {
        serve_(c);
      } catch (...) {
        // The serve function answers its own errors; a connection that broke is closed below.
      }
    }
    ::shutdown(r.fd, SHUT_WR);
    {
      std::lock_guard lock(mu_);
      if (!quit_) {
        served_.push_back(Pending{r.fd, r.peer, Clock::now(), true, true, {}, 0});
        r.fd = -1;
      }
    }
    if (r.fd >= 0) {
      close_counted(r.fd, r.peer);
    } else {
      wake();
    }
  }
}

}  // namespace facebooth::daemon
