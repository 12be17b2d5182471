// faceboothd GET /status: the routes (a pure function) and their cpp-httplib server (status_server.h).
#include "firmware-app/daemon/status_server.h"

#include <httplib.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>

#include "firmware-app/daemon/kiosk.h"
#include "pipeline/common/error.h"

namespace facebooth::daemon {

namespace {

std::string describe(const StatusEndpoint& e) {
  return e.kind == StatusEndpoint::Kind::Unix ? "unix:" + e.path : e.host + ":" + std::to_string(e.port);
}

constexpr mode_t kSocketMode = 0660;

// The unix socket's file: nothing at `path`, or a stale socket (removed);
// a socket someone answers on, or anything else, is refused.
void clear_socket_path(const std::string& path, const std::string& subject) {
  sockaddr_un a{};
  if (path.size() >= sizeof a.sun_path) {
    throw Error(subject, "socket path longer than " + std::to_string(sizeof a.sun_path - 1) + " bytes");
  }
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) return;
  if (!S_ISSOCK(st.st_mode)) throw Error(subject, "exists and is not a socket; not replacing it");
  a.sun_family = AF_UNIX;
  std::memcpy(a.sun_path, path.c_str(), path.size() + 1);
  const int probe = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  const bool live = probe >= 0 && ::connect(probe, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  if (probe >= 0) ::close(probe);
  if (live) throw Error(subject, "in use by another program");
  ::unlink(path.c_str());
}

}  // namespace

HttpReply route_status_request(const std::string& method, const std::string& path,
                               const std::function<std::string()>& body) {
  HttpReply r;
  if (path != "/status" && path != "/status.json" && path != "/") {
    r.status = 404;
    r.content_type = "text/plain";
    r.body = "not found: try /status\n";
    return r;
  }
  if (method != "GET" && method != "HEAD") {
    r.status = 405;
    r.content_type = "text/plain";
    r.body = "only GET and HEAD\n";
    r.allow = "GET, HEAD";
    return r;
  }
  r.content_type = "application/json";
  r.body = body() + "\n";
  return r;
}

namespace {

// What one connection may cost: httplib 0.11 bounds the request line and
// each header line (8 KiB), not their number nor the time a slow client
// takes, so the streams below bound both.
constexpr size_t kMaxRequestBytes = 16 * 1024;            // request line + headers (+ any body) read
constexpr auto kReadTime = std::chrono::seconds(2);       // to send the whole request
constexpr auto kWriteTime = std::chrono::seconds(2);      // per write of the reply
constexpr int kWorkers = 4;                               // connections served at once (a kiosk preview stream holds one)
constexpr int kMaxWaiting = 16;                           // accepted beyond this: closed unanswered

// A client's bytes as httplib::Stream, with the limits above.
class LimitedSocketStream final : public httplib::Stream {
 public:
  explicit LimitedSocketStream(int fd) : fd_(fd), read_deadline_(std::chrono::steady_clock::now() + kReadTime) {}
  bool is_readable() const override { return wait(POLLIN, read_deadline_); }
  bool is_writable() const override { return wait(POLLOUT, std::chrono::steady_clock::now() + kWriteTime); }
  ssize_t read(char* ptr, size_t size) override {
    if (read_ >= kMaxRequestBytes || !is_readable()) return -1;
    ssize_t n;
    do {
      n = ::recv(fd_, ptr, std::min(size, kMaxRequestBytes - read_), 0);
    } while (n < 0 && errno == EINTR);
    if (n > 0) read_ += static_cast<size_t>(n);
    return n;
  }
  ssize_t write(const char* ptr, size_t size) override {
    if (!is_writable()) return -1;
    ssize_t n;
    do {
      n = ::send(fd_, ptr, size, MSG_NOSIGNAL);
    } while (n < 0 && errno == EINTR);
    return n;
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip.clear();
    port = 0;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip.clear();
    port = 0;
  }
  socket_t socket() const override { return fd_; }

 private:
  bool wait(short events, std::chrono::steady_clock::time_point deadline) const {
    while (true) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return false;
      pollfd p{fd_, events, 0};
      const int r = ::poll(&p, 1, static_cast<int>(left.count()));
      if (r < 0 && errno == EINTR) continue;
      return r > 0 && (p.revents & (events | POLLHUP)) != 0;
    }
  }
  int fd_;
  std::chrono::steady_clock::time_point read_deadline_;
  size_t read_ = 0;
};

// A request held in memory (http_response), with the same byte limit.
class MemoryStream final : public httplib::Stream {
 public:
  explicit MemoryStream(const std::string& in) : in_(in) {}
  bool is_readable() const override { return pos_ < in_.size(); }
  bool is_writable() const override { return true; }
  ssize_t read(char* ptr, size_t size) override {
    if (pos_ >= kMaxRequestBytes) return -1;
    const size_t n = std::min({size, in_.size() - pos_, kMaxRequestBytes - pos_});
    std::memcpy(ptr, in_.data() + pos_, n);
    pos_ += n;
    return static_cast<ssize_t>(n);
  }
  ssize_t write(const char* ptr, size_t size) override {
    out.append(ptr, size);
    return static_cast<ssize_t>(size);
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip.clear();
    port = 0;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip.clear();
    port = 0;
  }
  socket_t socket() const override { return INVALID_SOCKET; }
  std::string out;

 private:
  const std::string& in_;
  size_t pos_ = 0;
};

// httplib's thread pool, counting the connections accepted and not yet
// started, so that a flood of them is closed instead of queued (each holds a
// file descriptor the booth needs for its camera and files).
class CountingPool final : public httplib::TaskQueue {
 public:
  explicit CountingPool(std::atomic<int>& waiting) : pool_(kWorkers), waiting_(waiting) {}
  void enqueue(std::function<void()> fn) override {
    ++waiting_;
    pool_.enqueue(std::move(fn));
  }
  void shutdown() override { pool_.shutdown(); }

 private:
  httplib::ThreadPool pool_;
  std::atomic<int>& waiting_;
};

}  // namespace

// httplib::Server set up for the routes and the socket mode (status_server.h).
// Both ways in go through httplib's own request parser and response writer
// (process_request): a connection (process_and_close_socket, overridden for
// the limits above) and a request in memory (handle()).
class StatusHttp : public httplib::Server {
 public:
  StatusHttp(std::function<std::string()> body, bool unix_socket, Kiosk* kiosk = nullptr)
      : body_(std::move(body)), kiosk_(kiosk) {
    new_task_queue = [this] { return new CountingPool(waiting_); };
    set_payload_max_length(4096);
    set_default_headers({{"Cache-Control", "no-store"}});
    // Runs on the listening socket before bind(2) (httplib calls it in
    // between). Unix: the socket inode's mode becomes the file's (less the
    // umask), so the file never exists with more than 0660. TCP:
    // SO_REUSEADDR only — httplib's default also sets SO_REUSEPORT, which
    // would let another process of our user bind the port and take our clients.
    set_socket_options([unix_socket](socket_t fd) {
      if (unix_socket) {
        ::fchmod(fd, kSocketMode);
      } else {
        const int one = 1;
        ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
      }
    });
    // Every request the library could parse goes to route_status_request; no
    // body is read, nothing is served from files.
    set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      try {
        if (kiosk_ && kiosk_->handle(req, res)) return HandlerResponse::Handled;
      } catch (const std::exception&) {
        res = httplib::Response();
        res.status = 500;
        res.set_content("internal error\n", "text/plain");
        return HandlerResponse::Handled;
      }
      HttpReply r;
      try {
        r = route_status_request(req.method, req.path, body_);
      } catch (const std::exception&) {
        r = HttpReply{500, "text/plain", "internal error\n", ""};
      }
      res.status = r.status;
      if (!r.allow.empty()) res.set_header("Allow", r.allow);
      res.set_content(r.body, r.content_type.c_str());
      return HandlerResponse::Handled;
    });
    // httplib's own would put e.what() in a response header.
    set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
      res.status = 500;
      res.set_content("internal error\n", "text/plain");
    });
  }

  std::string handle(const std::string& request) {
    MemoryStream s(request);
    bool closed = false;
    process_request(s, true, closed, nullptr);
    return s.out;
  }

 private:
  // One request a connection (Connection: close): no keep-alive, no pipelining.
  bool process_and_close_socket(socket_t sock) override {
    if (--waiting_ >= kMaxWaiting) {  // a flood: no answer, no waiting
      ::close(sock);
      return true;
    }
    LimitedSocketStream s(sock);
    bool closed = false;
    process_request(s, true, closed, nullptr);
    // Closing with unread bytes (a body, a pipelined request) would reset
    // the connection and could destroy the reply before the client reads it:
    // end our side, then drain theirs briefly (each wait ≤ 100 ms, ≤ 64 KiB).
    ::shutdown(sock, SHUT_WR);
    char sink[4096];
    for (int i = 0; i < 16; ++i) {
      pollfd p{sock, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0 || ::recv(sock, sink, sizeof sink, MSG_DONTWAIT) <= 0) break;
    }
    ::close(sock);
    return true;
  }

  std::function<std::string()> body_;
  Kiosk* kiosk_;
  std::atomic<int> waiting_{0};
};

std::string http_response(const std::string& request, const std::function<std::string()>& body) {
  if (request.empty()) return {};
  try {
    return StatusHttp(body, false).handle(request);
  } catch (const std::exception&) {
    return "HTTP/1.1 500 Internal Server Error\r\nContent-Length: 0\r\nConnection: close\r\n\r\n";
  }
}

StatusServer::StatusServer(const StatusEndpoint& endpoint, std::function<std::string()> body, Kiosk* kiosk)
    : endpoint_(endpoint), body_(std::move(body)) {
  if (endpoint_.kind == StatusEndpoint::Kind::None) return;
  const std::string subject = "status " + describe(endpoint_);
  const bool unix_socket = endpoint_.kind == StatusEndpoint::Kind::Unix;
  if (unix_socket) clear_socket_path(endpoint_.path, subject);
  server_ = std::make_unique<StatusHttp>(body_, unix_socket, kiosk);
  StatusHttp& s = *server_;

  errno = 0;
  if (unix_socket) {
    s.set_address_family(AF_UNIX);
    if (!s.bind_to_port(endpoint_.path, 1)) {  // AF_UNIX: the port is not used
      throw Error(subject, std::string("cannot bind (") + (errno ? std::strerror(errno) : "unknown error") + ")");
    }
    bound_unix_ = true;
    // Widen only: the umask may have taken group write away (UMask=0027).
    if (::chmod(endpoint_.path.c_str(), kSocketMode) != 0) {
      const std::string m = std::strerror(errno);
      ::unlink(endpoint_.path.c_str());
      throw Error(subject, "cannot set mode 0660 (" + m + ")");
    }
  } else {
    s.set_address_family(AF_INET);
    const bool ok = endpoint_.port == 0 ? (port_ = s.bind_to_any_port("127.0.0.1")) > 0
                                        : s.bind_to_port("127.0.0.1", endpoint_.port);
    if (!ok) throw Error(subject, std::string("cannot bind (") + (errno ? std::strerror(errno) : "unknown error") + ")");
    if (endpoint_.port != 0) port_ = endpoint_.port;
  }
  thread_ = std::thread([this] {
    server_->listen_after_bind();
    finished_ = true;
  });
  // httplib's stop() only takes effect once the loop runs: wait for it, so
  // that stop() right after construction cannot miss.
  while (!server_->is_running() && !finished_) std::this_thread::sleep_for(std::chrono::microseconds(200));
}

StatusServer::~StatusServer() {
  stop();
  if (bound_unix_) ::unlink(endpoint_.path.c_str());
}

void StatusServer::stop() {
  if (!thread_.joinable()) return;
  server_->stop();
  thread_.join();
}

}  // namespace facebooth::daemon
