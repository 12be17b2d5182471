// faceboothd: the visitor takes the result home — expiring links to it on a
// second listener on the booth's LAN, shown on the result screen as a QR code.
//
// Contract:
// - ShareLinks (thread-safe) holds the links, in memory only (a restart ends
//   them all; nothing secret is written to disk). link_for(id, result) gives
//   job `id`'s live link, or makes one: a token of 192 random bits
//   (getrandom(2), 48 hex digits), alive for expires_min and for
//   max_downloads downloads (a GET without Range, or with one from byte 0, is
//   one; the player's other range requests ride on it; HEAD is none), URL
//   "<base>/r/<token>". base: [share] url, else http://<address>:<port> with
//   the listen address, or for 0.0.0.0 the first IPv4 address of an
//   interface that is up and not loopback (Error "no LAN address" when there
//   is none). revoke(id) ends a job's links at once (its video deleted).
//   open(token, counts) is the listener's lookup: the result's path while the
//   link lives (counting a download when `counts`), else nullopt — an
//   unknown, expired, used-up or revoked link, or a result no longer on disk,
//   are one and the same to a client.
// - qr_png(text): the QR code of `text` (libqrencode, error correction M,
//   8 px a module, a 4-module quiet zone) as a PNG. Throws Error if `text`
//   cannot be encoded.
// - ShareServer serves ShareLinks on [share] listen (IPv4; HttpLimits from
//   share_limits(): 64 connections, 8 a peer, 4 workers, 2 s for the request
//   line, 4 s for the headers, 10 s a write, 10 min a reply) and answers only
//   GET/HEAD /r/<token>: the video/mp4 (Content-Disposition inline, filename
//   facebooth.mp4; single Range requests, 206; a range outside the file: 416),
//   streamed from the file opened at the request (a deletion during a
//   download ends no download in progress, and no later one starts).
//   Everything else — /, /status, /kiosk…, other methods, a bad or dead token
//   — is one 404; no Host check (the token is the key; nothing else is there).
// Thread safety: ShareLinks' members from any thread; the server's routes
// run on its workers.
#pragma once

#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/http_limits.h"

namespace facebooth::daemon {

std::string new_share_token();  // 48 hex digits from getrandom(2); throws Error when there is no randomness
std::string qr_png(const std::string& text);
HttpLimits share_limits();
// http://<first up, non-loopback IPv4 address>; "" when the booth has none.
std::string lan_address();

class ShareLinks {
 public:
  using Clock = std::chrono::steady_clock;
  // `now`: the clock the links expire by (tests give their own); empty: steady_clock.
  ShareLinks(const ShareConfig& cfg, int bound_port, std::function<Clock::time_point()> now = {});

  struct Offer {
    std::string url, token;
    double expires_in_s = 0;
    int downloads_left = 0;
  };
  Offer link_for(const std::string& id, const std::string& result_path);  // throws Error (no base address)
  std::optional<Offer> live(const std::string& id);
  void revoke(const std::string& id);
  std::optional<std::string> open(const std::string& token, bool counts);
  std::string base_url() const;  // throws Error when there is none

 private:
  struct Link {
    std::string id, path;
    Clock::time_point expires;
    int downloads_left;
  };
  void drop_dead_locked(Clock::time_point now);
  Offer offer_locked(const std::string& token, const Link& l, Clock::time_point now) const;

  ShareConfig cfg_;
  int port_;
  std::function<Clock::time_point()> now_;
  mutable std::mutex mu_;
  std::map<std::string, Link> by_token_;
};

class ShareHttp;     // httplib::Server with the one route (share.cpp)
class HttpListener;  // http_listener.h

class ShareServer {
 public:
  // Binds [share] listen (Error "share <host>:<port>: cannot bind (…)").
  // `links` must outlive the server; bind() first, then serve(links).
  explicit ShareServer(const ShareConfig& cfg);
  ~ShareServer();
  ShareServer(const ShareServer&) = delete;
  ShareServer& operator=(const ShareServer&) = delete;
  int port() const { return port_; }
  void serve(ShareLinks& links, const HttpLimits& limits = share_limits());
  void stop();

 private:
  int fd_ = -1, port_ = 0;
  std::unique_ptr<ShareHttp> http_;
  std::unique_ptr<HttpListener> listener_;
};

}  // namespace facebooth::daemon
