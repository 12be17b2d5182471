// faceboothd: the GET /status endpoint for a kiosk screen, on cpp-httplib.
//
// Contract:
// - route_status_request(method, path, body) is everything the endpoint
//   serves, as a pure function (no socket; tests and fuzzers call it):
//     GET|HEAD  /status, /status.json, /  -> 200 application/json, body() + "\n"
//     any other method on those paths      -> 405, Allow: GET, HEAD
//     any other path                       -> 404 text/plain
//   `path` is the request target without its query string. Nothing in the
//   request ever becomes a file name: the only thing read is body().
// - StatusServer serves it with Debian's cpp-httplib (0.11; the HTTP parsing
//   is the library's): on 127.0.0.1:<port> (loopback only; port 0 picks a
//   free one, see port()) or on a unix socket created mode 0660 (fchmod(2)
//   on the socket before bind(2), so the file is never more permissive than
//   0660 whatever the umask, then widened to exactly 0660 — group members
//   may connect; others may not). A stale socket file is replaced; a live
//   one or anything that is not a socket is refused.
// - With a Kiosk, requests under /kiosk are its (kiosk.h) — among them an
//   MJPEG stream that holds a worker while it is watched; hence 4 workers.
// - Limits: one request per connection (Connection: close), 4 workers, read
//   and write timeouts 2 s, request line and each header line ≤ 8 KiB
//   (httplib: longer -> 414/400, connection closed), no request body read.
//   The number of header lines is not bounded by httplib 0.11, so the socket
//   must only be reachable by trusted local users (it is: loopback or 0660).
// - The constructor binds (Error "status <endpoint>: <problem>" if it
//   cannot) and starts serving; stop()/destructor stop it (waiting for a
//   request in progress, at most the 2 s timeouts) and remove the socket file.
// Thread safety: body() is called from the server's worker threads.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "firmware-app/daemon/config.h"

namespace facebooth::daemon {

struct HttpReply {
  int status = 200;
  std::string content_type;
  std::string body;
  std::string allow;  // 405: the methods the path accepts
};

HttpReply route_status_request(const std::string& method, const std::string& path,
                               const std::function<std::string()>& body);

// The bytes the server sends back to a client that sends `request` and then
// closes its side: httplib's own request parsing and response writing (the
// code the socket runs, over an in-memory stream) around
// route_status_request. "HTTP/1.1 <code> ...", always Connection: close.
// Never throws; empty only when `request` is empty (nothing to answer).
std::string http_response(const std::string& request, const std::function<std::string()>& body);

class StatusHttp;  // httplib::Server configured for the routes above (status_server.cpp)
class Kiosk;       // kiosk.h: /kiosk routes, tried before the ones above when given

class StatusServer {
 public:
  // kiosk: nullable; must outlive the server.
  StatusServer(const StatusEndpoint& endpoint, std::function<std::string()> body, Kiosk* kiosk = nullptr);
  ~StatusServer();
  StatusServer(const StatusServer&) = delete;
  StatusServer& operator=(const StatusServer&) = delete;

  void stop();
  int port() const { return port_; }  // the bound port (Tcp; useful with port 0 in tests)

 private:
  StatusEndpoint endpoint_;
  std::function<std::string()> body_;
  std::unique_ptr<StatusHttp> server_;
  bool bound_unix_ = false;
  int port_ = 0;
  std::atomic<bool> finished_{false};  // the serving loop returned
  std::thread thread_;
};

}  // namespace facebooth::daemon
