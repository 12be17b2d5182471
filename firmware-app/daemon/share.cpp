// faceboothd share links: tokens, the QR code, the LAN listener's one route (share.h).
#include "firmware-app/daemon/share.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>
#include <qrencode.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "firmware-app/daemon/http_listener.h"
#include "pipeline/common/error.h"

namespace facebooth::daemon {

namespace {

constexpr size_t kTokenBytes = 24;  // 192 bits
constexpr int kModulePx = 8, kQuietModules = 4;

bool is_token(const std::string& t) {
  return t.size() == 2 * kTokenBytes &&
         std::all_of(t.begin(), t.end(), [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

}  // namespace

std::string new_share_token() {
  unsigned char raw[kTokenBytes];
  size_t got = 0;
  while (got < sizeof raw) {
    const ssize_t n = ::getrandom(raw + got, sizeof raw - got, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw Error("share link", std::string("no random numbers (") + std::strerror(errno) + ")");
    got += static_cast<size_t>(n);
  }
  static const char* digits = "0123456789abcdef";
  std::string t;
  t.reserve(2 * sizeof raw);
  for (const unsigned char b : raw) {
    t += digits[b >> 4];
    t += digits[b & 15];
  }
  return t;
}

std::string qr_png(const std::string& text) {
  QRcode* code = QRcode_encodeString(text.c_str(), 0, QR_ECLEVEL_M, QR_MODE_8, 1);
  if (!code) throw Error("QR code", std::string("cannot encode the link (") + std::strerror(errno) + ")");
  const int n = code->width, side = (n + 2 * kQuietModules) * kModulePx;
  cv::Mat img(side, side, CV_8UC1, cv::Scalar(255));
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      if (code->data[y * n + x] & 1) {
        img(cv::Rect((x + kQuietModules) * kModulePx, (y + kQuietModules) * kModulePx, kModulePx, kModulePx)).setTo(0);
      }
    }
  }
  QRcode_free(code);
  std::vector<uchar> png;
  cv::imencode(".png", img, png);
  return std::string(png.begin(), png.end());
}

HttpLimits share_limits() {
  HttpLimits l;
  l.max_connections = 64;
  l.max_per_peer = 8;
  l.workers = 4;
  l.max_waiting = 16;
  l.write_s = 10;    // a phone on a busy wireless network
  l.reply_s = 600;   // a long result over a slow one
  return l;
}

std::string lan_address() {
  ifaddrs* list = nullptr;
  if (::getifaddrs(&list) != 0) return {};
  std::string found;
  for (const ifaddrs* i = list; i && found.empty(); i = i->ifa_next) {
    if (!i->ifa_addr || i->ifa_addr->sa_family != AF_INET) continue;
    if (!(i->ifa_flags & IFF_UP) || (i->ifa_flags & IFF_LOOPBACK)) continue;
    char text[INET_ADDRSTRLEN] = "";
    ::inet_ntop(AF_INET, &reinterpret_cast<const sockaddr_in*>(i->ifa_addr)->sin_addr, text, sizeof text);
    found = text;
  }
  ::freeifaddrs(list);
  return found;
}

// ---------------------------------------------------------------- links

ShareLinks::ShareLinks(const ShareConfig& cfg, int bound_port, std::function<Clock::time_point()> now)
    : cfg_(cfg), port_(bound_port), now_(std::move(now)) {
  if (!now_) now_ = [] { return Clock::now(); };
}

std::string ShareLinks::base_url() const {
  if (!cfg_.url.empty()) return cfg_.url;
  std::string host = cfg_.host;
  if (host == "0.0.0.0") host = lan_address();
  if (host.empty()) throw Error("share link", "no LAN address (no network interface is up); set [share] url");
  return "http://" + host + ":" + std::to_string(port_);
}

void ShareLinks::drop_dead_locked(Clock::time_point now) {
  for (auto it = by_token_.begin(); it != by_token_.end();) {
    if (now >= it->second.expires || it->second.downloads_left <= 0) {
      it = by_token_.erase(it);
    } else {
      ++it;
    }
  }
}

ShareLinks::Offer ShareLinks::offer_locked(const std::string& token, const Link& l, Clock::time_point now) const {
  Offer o;
  o.token = token;
  o.url = base_url() + "/r/" + token;
  o.expires_in_s = std::chrono::duration<double>(l.expires - now).count();
  o.downloads_left = l.downloads_left;
  return o;
}

ShareLinks::Offer ShareLinks::link_for(const std::string& id, const std::string& result_path) {
  const std::string base = base_url();  // before a link exists that no one could reach
  std::lock_guard lock(mu_);
  const Clock::time_point now = now_();
  drop_dead_locked(now);
  for (const auto& [token, l] : by_token_) {
    if (l.id == id && l.path == result_path) return offer_locked(token, l, now);
  }
  const std::string token = new_share_token();
  const auto life = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(cfg_.expires_min * 60));
  const Link& l = by_token_[token] = Link{id, result_path, now + life, cfg_.max_downloads};
  return offer_locked(token, l, now);
}

std::optional<ShareLinks::Offer> ShareLinks::live(const std::string& id) {
  std::lock_guard lock(mu_);
  const Clock::time_point now = now_();
  drop_dead_locked(now);
  for (const auto& [token, l] : by_token_) {
    if (l.id == id) return offer_locked(token, l, now);
  }
  return std::nullopt;
}

void ShareLinks::revoke(const std::string& id) {
  std::lock_guard lock(mu_);
  for (auto it = by_token_.begin(); it != by_token_.end();) {
    if (it->second.id == id) {
      it = by_token_.erase(it);
    } else {
      ++it;
    }
  }
}

std::optional<std::string> ShareLinks::open(const std::string& token, bool counts) {
  if (!is_token(token)) return std::nullopt;
  std::lock_guard lock(mu_);
  drop_dead_locked(now_());
  const auto it = by_token_.find(token);
  if (it == by_token_.end()) return std::nullopt;
  struct stat st {};
  if (::stat(it->second.path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) {  // deleted: the link with it
    by_token_.erase(it);
    return std::nullopt;
  }
  const std::string path = it->second.path;
  if (counts) --it->second.downloads_left;  // the last one allowed is served; then the link is gone
  return path;
}

// ---------------------------------------------------------------- the listener

class ShareHttp : public httplib::Server {
 public:
  explicit ShareHttp(ShareLinks& links) : links_(links) {
    set_payload_max_length(4096);
    set_default_headers({{"Cache-Control", "no-store"}, {"Referrer-Policy", "no-referrer"},
                         {"X-Content-Type-Options", "nosniff"}});
    set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      try {
        route(req, res);
      } catch (const std::exception&) {
        res = httplib::Response();
        not_found(res);
      }
      return HandlerResponse::Handled;
    });
    set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr) { not_found(res); });
  }

  void serve(HttpConnection& c) {
    bool closed = false;
    process_request(c, true, closed, nullptr);
  }
  void serving(int fd) { svr_sock_ = fd; }
  void stop_serving() { svr_sock_ = INVALID_SOCKET; }

 private:
  static void not_found(httplib::Response& res) {
    res.status = 404;
    res.set_content("This link has expired, or the video was deleted.\n", "text/plain; charset=utf-8");
  }

  void route(const httplib::Request& req, httplib::Response& res) {
    const bool get = req.method == "GET", head = req.method == "HEAD";
    const std::string token = req.path.rfind("/r/", 0) == 0 ? req.path.substr(3) : std::string();
    const std::optional<std::string> path = (get || head) ? links_.open(token, false) : std::nullopt;
    if (!path) return not_found(res);
    const int fd = ::open(path->c_str(), O_RDONLY | O_CLOEXEC);
    struct stat st {};
    if (fd < 0 || ::fstat(fd, &st) != 0 || st.st_size <= 0) {
      if (fd >= 0) ::close(fd);
      return not_found(res);
    }
    const auto size = static_cast<ssize_t>(st.st_size);
    // One range within the file, or none (httplib applies it: 206).
    bool from_start = true;
    if (!req.ranges.empty()) {
      const auto [a, b] = req.ranges.front();
      const bool ok = req.ranges.size() == 1 && (a >= 0 ? a < size && (b == -1 || (b >= a && b < size)) : b > 0);
      if (!ok) {
        ::close(fd);
        res.status = 416;
        res.set_header("Content-Range", "bytes */" + std::to_string(size));
        res.set_content("range not satisfiable\n", "text/plain");
        return;
      }
      from_start = a == 0 || (a < 0 && b >= size);
    }
    if (get && from_start && !links_.open(token, true)) {  // used up meanwhile
      ::close(fd);
      return not_found(res);
    }
    res.set_header("Content-Disposition", "inline; filename=\"facebooth.mp4\"");
    res.set_header("Accept-Ranges", "bytes");
    auto file = std::make_shared<int>(fd);
    res.set_content_provider(
        static_cast<size_t>(size), "video/mp4",
        [file](size_t offset, size_t length, httplib::DataSink& sink) {
          char buf[64 * 1024];
          const ssize_t n = ::pread(*file, buf, std::min(length, sizeof buf), static_cast<off_t>(offset));
          return n > 0 && sink.write(buf, static_cast<size_t>(n));
        },
        [file](bool) { ::close(*file); });
  }

  ShareLinks& links_;
};

ShareServer::ShareServer(const ShareConfig& cfg) {
  const std::string subject = "share " + cfg.host + ":" + std::to_string(cfg.port);
  fd_ = listen_tcp(cfg.host, cfg.port, subject);
  port_ = bound_port(fd_);
}

ShareServer::~ShareServer() {
  stop();
  if (fd_ >= 0) ::close(fd_);
}

void ShareServer::serve(ShareLinks& links, const HttpLimits& limits) {
  http_ = std::make_unique<ShareHttp>(links);
  http_->serving(fd_);
  const int fd = fd_;
  fd_ = -1;  // the listener's now
  listener_ = std::make_unique<HttpListener>(fd, limits, [this](HttpConnection& c) { http_->serve(c); });
}

void ShareServer::stop() {
  if (!listener_) return;
  http_->stop_serving();
  listener_->stop();
}

}  // namespace facebooth::daemon
