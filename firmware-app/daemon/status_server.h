// faceboothd: a tiny GET /status server for a kiosk screen.
//
// Hand-written on purpose: Debian 12 has no small, maintained C++ HTTP server
// library that fits an appliance daemon (cpp-httplib is not packaged;
// libmicrohttpd is C and far more than one read-only endpoint needs). So this
// serves exactly one thing and nothing else:
//   GET /status (or /status.json) -> 200, application/json, the StatusBoard's json()
//   GET /                          -> 200, the same (a browser pointed at the port)
//   anything else                  -> 404 / 405 / 400, and the connection closes.
// HTTP/1.0 semantics (Connection: close), requests up to 4 KiB, a client
// that sends nothing for 2 s is dropped; clients are served one at a time on
// the server's own thread (a status poll takes microseconds), so a stuck or
// hostile client cannot starve the daemon's state machine.
// Listens on 127.0.0.1:<port> (loopback only) or a unix socket (mode 0660,
// replacing a stale socket file). The constructor binds (Error
// "status <endpoint>: <problem>" if it cannot); stop()/destructor end the
// thread within one poll and remove the socket file.
#pragma once

#include <functional>
#include <string>
#include <thread>

#include "firmware-app/daemon/config.h"

namespace facebooth::daemon {

class StatusServer {
 public:
  StatusServer(const StatusEndpoint& endpoint, std::function<std::string()> body);
  ~StatusServer();
  StatusServer(const StatusServer&) = delete;
  StatusServer& operator=(const StatusServer&) = delete;

  void stop();
  int port() const { return port_; }  // the bound port (Tcp; useful with port 0 in tests)

 private:
  void run();
  void serve(int fd);

  StatusEndpoint endpoint_;
  std::function<std::string()> body_;
  int listen_fd_ = -1;
  int wake_[2] = {-1, -1};
  int port_ = 0;
  std::thread thread_;
};

// "HTTP/1.0 <code> ..." response for one request's text (the parser, kept
// apart from the sockets so tests can feed it anything).
std::string http_response(const std::string& request, const std::function<std::string()>& body);

}  // namespace facebooth::daemon
