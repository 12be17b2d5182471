// faceboothd GET /status: the routes (a pure function) and their cpp-httplib server (status_server.h).
#include "firmware-app/daemon/status_server.h"

#include <httplib.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstring>

#include "firmware-app/daemon/http_listener.h"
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

std::vector<std::string> served_host_names(int port) {
  std::vector<std::string> names;
  for (const char* host : {"127.0.0.1", "localhost", "[::1]"}) {
    names.push_back(std::string(host) + ":" + std::to_string(port));
    if (port == 80) names.emplace_back(host);  // a browser leaves the default port out
  }
  return names;
}

namespace {

std::string trimmed_lower(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return {};
  std::string t = s.substr(b, s.find_last_not_of(" \t") - b + 1);
  for (char& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return t;
}

HttpReply refusal(int status, std::string text) { return HttpReply{status, "text/plain", std::move(text), ""}; }

}  // namespace

std::optional<HttpReply> refuse_foreign_request(const RequestOrigin& r, const std::vector<std::string>& names) {
  const auto ours = [&](const std::string& name) { return std::find(names.begin(), names.end(), name) != names.end(); };
  if (r.host.size() > 1) return refusal(400, "more than one Host header\n");
  if (r.host.empty()) {
    if (r.version != "HTTP/1.0") return refusal(400, "no Host header\n");
  } else if (!ours(trimmed_lower(r.host.front()))) {
    std::string list;
    for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
    return refusal(421, "this booth answers only to " + list + "\n");
  }
  if (r.origin.size() > 1) return refusal(403, "more than one Origin header\n");
  if (!r.origin.empty()) {
    const std::string o = trimmed_lower(r.origin.front());
    if (o.rfind("http://", 0) != 0 || !ours(o.substr(7))) return refusal(403, "requests from other web pages are refused\n");
  }
  for (const std::string& site : r.fetch_site) {
    const std::string v = trimmed_lower(site);
    if (v != "same-origin" && v != "none") return refusal(403, "requests from other web pages are refused\n");
  }
  return std::nullopt;
}

namespace {

constexpr size_t kMaxRequestBytes = 16 * 1024;  // request line + headers (+ any body) read: HttpLimits' default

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

}  // namespace

// httplib::Server set up for the routes (status_server.h), never listening
// itself: HttpListener (http_listener.h) owns the socket and hands each
// admitted connection to serve(); http_response hands it a request in
// memory. Both go through httplib's own request parser and response writer
// (process_request).
class StatusHttp : public httplib::Server {
 public:
  StatusHttp(std::function<std::string()> body, bool unix_socket, Kiosk* kiosk = nullptr)
      : body_(std::move(body)), kiosk_(kiosk), check_origin_(!unix_socket) {
    set_payload_max_length(4096);
    set_default_headers({{"Cache-Control", "no-store"}});
    // Every request the library could parse goes to route_status_request; no
    // body is read, nothing is served from files.
    set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      if (check_origin_) {  // before anything is done (status_server.h)
        const auto values = [&](const char* name) {
          std::vector<std::string> v;
          for (size_t i = 0; i < req.get_header_value_count(name); ++i) v.push_back(req.get_header_value(name, i));
          return v;
        };
        const RequestOrigin from{req.version, values("Host"), values("Origin"), values("Sec-Fetch-Site")};
        if (const auto no = refuse_foreign_request(from, names_)) {
          res.status = no->status;
          res.set_content(no->body, no->content_type.c_str());
          return HandlerResponse::Handled;
        }
      }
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

  // The names the TCP listener answers to (served_host_names), set once bound.
  void set_port(int port) { names_ = served_host_names(port); }

  std::string handle(const std::string& request) {
    MemoryStream s(request);
    bool closed = false;
    process_request(s, true, closed, nullptr);
    return s.out;
  }

  // One request a connection (Connection: close): no keep-alive, no pipelining.
  void serve(HttpConnection& c) {
    bool closed = false;
    process_request(c, true, closed, [&c](httplib::Request& req) {
      if (kiosk_stream_path(req.path)) c.unlimited_reply();
    });
  }

  // httplib ends its content providers (the preview streams) once its
  // listening socket is gone: that socket is the listener's, and stop() ends them.
  void serving(int fd) { svr_sock_ = fd; }
  void stop_serving() { svr_sock_ = INVALID_SOCKET; }

 private:
  std::function<std::string()> body_;
  Kiosk* kiosk_;
  bool check_origin_;
  std::vector<std::string> names_;
};

std::string http_response(const std::string& request, const std::function<std::string()>& body, int port) {
  if (request.empty()) return {};
  try {
    StatusHttp server(body, false);
    server.set_port(port);
    return server.handle(request);
  } catch (const std::exception&) {
    return "HTTP/1.1 500 Internal Server Error\r\nContent-Length: 0\r\nConnection: close\r\n\r\n";
  }
}

StatusServer::StatusServer(const StatusEndpoint& endpoint, std::function<std::string()> body, Kiosk* kiosk,
                           const HttpLimits& limits)
    : endpoint_(endpoint), body_(std::move(body)) {
  if (endpoint_.kind == StatusEndpoint::Kind::None) return;
  const std::string subject = "status " + describe(endpoint_);
  const bool unix_socket = endpoint_.kind == StatusEndpoint::Kind::Unix;
  int fd = -1;
  if (unix_socket) {
    clear_socket_path(endpoint_.path, subject);
    fd = listen_unix(endpoint_.path, kSocketMode, subject);
    bound_unix_ = true;
  } else {
    fd = listen_tcp("127.0.0.1", endpoint_.port, subject);
    port_ = bound_port(fd);
  }
  server_ = std::make_unique<StatusHttp>(body_, unix_socket, kiosk);
  if (!unix_socket) server_->set_port(port_);
  server_->serving(fd);
  listener_ = std::make_unique<HttpListener>(fd, limits, [this](HttpConnection& c) { server_->serve(c); });
}

StatusServer::~StatusServer() {
  stop();
  if (bound_unix_) ::unlink(endpoint_.path.c_str());
}

void StatusServer::stop() {
  if (!listener_) return;
  server_->stop_serving();
  listener_->stop();
}

}  // namespace facebooth::daemon
