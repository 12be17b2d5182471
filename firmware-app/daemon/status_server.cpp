// faceboothd GET /status server: poll(2) on one listening socket (status_server.h).
#include "firmware-app/daemon/status_server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "pipeline/common/error.h"

namespace facebooth::daemon {

namespace {

std::string reply(int code, const char* reason, const std::string& type, const std::string& body) {
  return "HTTP/1.0 " + std::to_string(code) + " " + reason + "\r\nContent-Type: " + type +
         "\r\nContent-Length: " + std::to_string(body.size()) +
         "\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n" + body;
}

std::string describe(const StatusEndpoint& e) {
  return e.kind == StatusEndpoint::Kind::Unix ? "unix:" + e.path : e.host + ":" + std::to_string(e.port);
}

}  // namespace

std::string http_response(const std::string& request, const std::function<std::string()>& body) {
  const size_t eol = request.find("\r\n");
  const std::string line = request.substr(0, eol == std::string::npos ? request.find('\n') : eol);
  const size_t sp1 = line.find(' ');
  const size_t sp2 = sp1 == std::string::npos ? std::string::npos : line.find(' ', sp1 + 1);
  if (sp1 == std::string::npos || sp2 == std::string::npos || line.compare(sp2 + 1, 5, "HTTP/") != 0) {
    return reply(400, "Bad Request", "text/plain", "bad request\n");
  }
  const std::string method = line.substr(0, sp1);
  std::string target = line.substr(sp1 + 1, sp2 - sp1 - 1);
  target = target.substr(0, target.find('?'));
  if (method != "GET" && method != "HEAD") return reply(405, "Method Not Allowed", "text/plain", "only GET\n");
  if (target != "/status" && target != "/status.json" && target != "/") {
    return reply(404, "Not Found", "text/plain", "not found: try /status\n");
  }
  std::string r = reply(200, "OK", "application/json", body() + "\n");
  if (method == "HEAD") r = r.substr(0, r.find("\r\n\r\n") + 4);
  return r;
}

StatusServer::StatusServer(const StatusEndpoint& endpoint, std::function<std::string()> body)
    : endpoint_(endpoint), body_(std::move(body)) {
  const std::string subject = "status " + describe(endpoint_);
  if (endpoint_.kind == StatusEndpoint::Kind::Tcp) {
    listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (listen_fd_ < 0) throw Error(subject, std::strerror(errno));
    const int one = 1;
    ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(endpoint_.port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      const std::string m = std::strerror(errno);
      ::close(listen_fd_);
      throw Error(subject, "cannot bind (" + m + ")");
    }
    socklen_t len = sizeof a;
    ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
  } else if (endpoint_.kind == StatusEndpoint::Kind::Unix) {
    sockaddr_un a{};
    if (endpoint_.path.size() >= sizeof a.sun_path) throw Error(subject, "socket path too long");
    struct stat st {};
    if (::lstat(endpoint_.path.c_str(), &st) == 0) {
      if (!S_ISSOCK(st.st_mode)) throw Error(subject, "exists and is not a socket; not replacing it");
      ::unlink(endpoint_.path.c_str());
    }
    listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (listen_fd_ < 0) throw Error(subject, std::strerror(errno));
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, endpoint_.path.c_str(), sizeof a.sun_path - 1);
    if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      const std::string m = std::strerror(errno);
      ::close(listen_fd_);
      throw Error(subject, "cannot bind (" + m + ")");
    }
    ::chmod(endpoint_.path.c_str(), 0660);
  } else {
    return;
  }
  if (::listen(listen_fd_, 8) != 0 || ::pipe2(wake_, O_CLOEXEC) != 0) {
    const std::string m = std::strerror(errno);
    ::close(listen_fd_);
    throw Error(subject, "cannot listen (" + m + ")");
  }
  thread_ = std::thread([this] { run(); });
}

StatusServer::~StatusServer() {
  stop();
  if (listen_fd_ >= 0) ::close(listen_fd_);
  for (int fd : wake_) {
    if (fd >= 0) ::close(fd);
  }
  if (endpoint_.kind == StatusEndpoint::Kind::Unix && listen_fd_ >= 0) ::unlink(endpoint_.path.c_str());
}

void StatusServer::stop() {
  if (!thread_.joinable()) return;
  const char c = 'q';
  [[maybe_unused]] const ssize_t n = ::write(wake_[1], &c, 1);
  thread_.join();
}

void StatusServer::run() {
  while (true) {
    pollfd p[2] = {{listen_fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}};
    const int r = ::poll(p, 2, -1);
    if (r < 0) {
      if (errno == EINTR) continue;
      return;
    }
    if (p[1].revents) return;
    if (!(p[0].revents & POLLIN)) continue;
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (fd < 0) continue;  // EAGAIN, ECONNABORTED, EMFILE: try again later
    serve(fd);
    ::close(fd);
  }
}

void StatusServer::serve(int fd) {
  std::string req;
  char buf[1024];
  // Read until the end of the headers, 4 KiB or 2 s of silence.
  while (req.find("\r\n\r\n") == std::string::npos && req.find("\n\n") == std::string::npos && req.size() < 4096) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 2000) <= 0) break;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    req.append(buf, static_cast<size_t>(n));
  }
  if (req.empty()) return;
  const std::string out = http_response(req, body_);
  size_t sent = 0;
  while (sent < out.size()) {
    pollfd p{fd, POLLOUT, 0};
    if (::poll(&p, 1, 2000) <= 0) return;
    const ssize_t n = ::send(fd, out.data() + sent, out.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) return;
    sent += static_cast<size_t>(n);
  }
}

}  // namespace facebooth::daemon
