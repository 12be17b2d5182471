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
//   and the replies are the library's) over an HttpListener (http_listener.h:
//   the socket, admission caps, read timeouts, workers; `limits`): on
//   127.0.0.1:<port> (loopback only; port 0 picks a free one, see port()) or
//   on a unix socket created mode 0660 (fchmod(2) on the socket before
//   bind(2), so the file is never more permissive than 0660 whatever the
//   umask, then widened to exactly 0660 — group members may connect; others
//   may not). A stale socket file is replaced; a live one or anything that is
//   not a socket is refused.
// - With a Kiosk, requests under /kiosk are its (kiosk.h) — among them the
//   MJPEG preview streams, each holding a worker while it is watched (at most
//   8: the default 12 workers leave 4 for everything else) and exempt from
//   the whole-reply time limit.
// - Limits (HttpLimits' defaults): one request per connection (Connection:
//   close), 192 connections open in all and 96 from one address (more: 503 at
//   once), the request line within 2 s of connecting and the headers within
//   4 s (else 408), 16 KiB per request (request line and each header line ≤
//   8 KiB: 414/400), each write within 2 s, a reply within 30 s, no request
//   body read. A slow client holds a socket, never a worker.
// - The constructor binds (Error "status <endpoint>: <problem>" if it
//   cannot) and starts serving; stop()/destructor stop it (ending the
//   streams, waiting for replies in progress, each write at most 2 s) and
//   remove the socket file.
// Thread safety: body() is called from the server's worker threads.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/http_limits.h"

namespace facebooth::daemon {

struct HttpReply {
  int status = 200;
  std::string content_type;
  std::string body;
  std::string allow;  // 405: the methods the path accepts
};

HttpReply route_status_request(const std::string& method, const std::string& path,
                               const std::function<std::string()>& body);

// Who may ask (a pure function, checked on the TCP listener before anything
// is done — before a route runs, before the preview counts a viewer):
// - Host: the names of the listen address only, "127.0.0.1:<port>",
//   "localhost:<port>" and "[::1]:<port>" (case-insensitive; without
//   ":<port>" too when the port is 80). A web page whose own name a DNS
//   server re-points at 127.0.0.1 (DNS rebinding) sends its name: 421. None
//   on HTTP/1.1, or two: 400 (RFC 9112). HTTP/1.0 may leave it out (no
//   browser does).
// - Origin (any method; browsers send it on every POST): absent, or
//   "http://" + one of those names; anything else ("null" too): 403.
// - Sec-Fetch-Site: absent, "same-origin" or "none" (typed or launched, e.g.
//   `chromium --app=`); "same-site" or "cross-site" — another page, also one on
//   another loopback port, embedding the preview or the result: 403.
// The unix socket is not checked: no browser can reach it (mode 0660 is its
// gate), and its clients name no host.
struct RequestOrigin {
  std::string version;                   // "HTTP/1.1", "HTTP/1.0"
  std::vector<std::string> host;         // every Host header's value, in order
  std::vector<std::string> origin;       // every Origin header's value
  std::vector<std::string> fetch_site;   // every Sec-Fetch-Site header's value
};
std::vector<std::string> served_host_names(int port);
// nullopt: serve it; else the refusal (status, text/plain body).
std::optional<HttpReply> refuse_foreign_request(const RequestOrigin& request, const std::vector<std::string>& names);

// The bytes the server sends back to a client that sends `request` and then
// closes its side: httplib's own request parsing and response writing (the
// code the socket runs, over an in-memory stream) around
// route_status_request, with refuse_foreign_request for a listener on
// 127.0.0.1:<port>. "HTTP/1.1 <code> ...", always Connection: close.
// Never throws; empty only when `request` is empty (nothing to answer).
std::string http_response(const std::string& request, const std::function<std::string()>& body, int port = 8631);

class StatusHttp;    // httplib::Server configured for the routes above (status_server.cpp)
class HttpListener;  // http_listener.h: the socket, admission, head reading, workers
class Kiosk;       // kiosk.h: /kiosk routes, tried before the ones above when given

class StatusServer {
 public:
  // kiosk: nullable; must outlive the server.
  StatusServer(const StatusEndpoint& endpoint, std::function<std::string()> body, Kiosk* kiosk = nullptr,
               const HttpLimits& limits = HttpLimits());
  ~StatusServer();
  StatusServer(const StatusServer&) = delete;
  StatusServer& operator=(const StatusServer&) = delete;

  void stop();
  int port() const { return port_; }  // the bound port (Tcp; useful with port 0 in tests)

 private:
  StatusEndpoint endpoint_;
  std::function<std::string()> body_;
  std::unique_ptr<StatusHttp> server_;
  std::unique_ptr<HttpListener> listener_;
  bool bound_unix_ = false;
  int port_ = 0;
};

}  // namespace facebooth::daemon
