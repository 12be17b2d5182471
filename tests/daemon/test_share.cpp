// faceboothd share links (firmware-app/daemon/share.h): tokens, expiry and
// the download cap on a clock of the test's own, the QR code read back by
// Debian's zbarimg, and the LAN listener on loopback: the result behind its
// link and nothing else; and the daemon's "delete my video" and link routes
// end to end over HTTP.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <set>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/job.h"
#include "firmware-app/daemon/retention.h"
#include "firmware-app/daemon/share.h"
#include "pipeline/common/error.h"
#include "tests/daemon/booth.h"
#include "tests/daemon/daemon_test_util.h"

using namespace facebooth;
using namespace facebooth::daemon;
using namespace std::chrono_literals;
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

int code_of(const std::string& r) { return r.rfind("HTTP/1.1 ", 0) == 0 ? std::atoi(r.c_str() + 9) : -1; }
std::string body_of(const std::string& r) {
  const size_t e = r.find("\r\n\r\n");
  return e == std::string::npos ? "" : r.substr(e + 4);
}
std::string header_of(const std::string& r, const std::string& name) {
  const size_t at = r.find("\r\n" + name + ": ");
  if (at == std::string::npos || at > r.find("\r\n\r\n")) return "";
  const size_t from = at + 4 + name.size();
  return r.substr(from, r.find("\r\n", from) - from);
}

// stdout of a command, and its exit status.
std::string run(const std::string& cmd, int* status) {
  FILE* p = ::popen(cmd.c_str(), "r");
  REQUIRE(p);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  *status = ::pclose(p);
  return out;
}

bool have_zbarimg() {
  int st = 0;
  run("command -v zbarimg >/dev/null 2>&1", &st);
  return WIFEXITED(st) && WEXITSTATUS(st) == 0;
}

// A free loopback port (bound, read back, let go).
int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

ShareConfig loopback_share(double expires_min, int max_downloads) {
  ShareConfig c;
  c.enabled = true;
  c.host = "127.0.0.1";
  c.port = 0;
  c.expires_min = expires_min;
  c.max_downloads = max_downloads;
  return c;
}

}  // namespace

TEST_CASE("share tokens: 48 hex digits, 192 random bits, never the same", "[daemon][share][privacy]") {
  std::set<std::string> seen;
  int64_t ones = 0;
  for (int i = 0; i < 2000; ++i) {
    const std::string t = new_share_token();
    REQUIRE(t.size() == 48);
    for (const char c : t) {
      REQUIRE(((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f')));
      const int v = c <= '9' ? c - '0' : c - 'a' + 10;
      ones += __builtin_popcount(static_cast<unsigned>(v));
    }
    seen.insert(t);
  }
  CHECK(seen.size() == 2000);
  const double fraction = static_cast<double>(ones) / (2000.0 * 192);
  CHECK(fraction == Approx(0.5).margin(0.005));  // 384000 bits: 5 sigma is 0.004
}

TEST_CASE("share links: one live link a take, expiry, the download cap, revoke, a deleted file", "[daemon][share][privacy]") {
  const std::string dir = test::fresh_dir("share-links");
  const std::string video = dir + "/take-20240101-000000-1.mp4";
  test::write_text(video, "video");
  ShareLinks::Clock::time_point now = ShareLinks::Clock::now();
  ShareLinks links(loopback_share(30, 3), 8633, [&] { return now; });
  const ShareLinks::Offer a = links.link_for("take-20240101-000000-1", video);
  CHECK(a.url == "http://127.0.0.1:8633/r/" + a.token);
  CHECK(a.expires_in_s == Approx(1800));
  CHECK(a.downloads_left == 3);
  now += 10min;
  const ShareLinks::Offer same = links.link_for("take-20240101-000000-1", video);
  CHECK(same.token == a.token);  // the QR code shown stays the same
  CHECK(same.expires_in_s == Approx(1200));
  REQUIRE(links.live("take-20240101-000000-1"));
  CHECK(links.live("take-20240101-000000-1")->token == a.token);
  CHECK_FALSE(links.live("take-20240101-000000-2"));
  // Downloads: three, counted; lookups that do not count are free.
  CHECK(links.open(a.token, false) == video);
  CHECK(links.open(a.token, true) == video);
  CHECK(links.open(a.token, true) == video);
  CHECK(links.live("take-20240101-000000-1")->downloads_left == 1);
  CHECK(links.open(a.token, true) == video);  // the last one is served
  CHECK_FALSE(links.open(a.token, false));     // then the link is gone
  CHECK_FALSE(links.live("take-20240101-000000-1"));
  // A new link for the take: another token; it expires at 30 min.
  const ShareLinks::Offer b = links.link_for("take-20240101-000000-1", video);
  CHECK(b.token != a.token);
  now += 29min + 59s;
  CHECK(links.open(b.token, false) == video);
  now += 1s;
  CHECK_FALSE(links.open(b.token, false));
  // Revoked, or the video deleted: dead at once.
  const ShareLinks::Offer c = links.link_for("take-20240101-000000-1", video);
  links.revoke("take-20240101-000000-1");
  CHECK_FALSE(links.open(c.token, false));
  const ShareLinks::Offer d = links.link_for("take-20240101-000000-1", video);
  fs::remove(video);
  CHECK_FALSE(links.open(d.token, false));
  // Nothing that is not a live token opens anything.
  for (const std::string& t : {std::string(), std::string(48, '0'), d.token.substr(1), "../" + d.token, d.token + "x"})
    CHECK_FALSE(links.open(t, false));
  // The base: [share] url, else the listen address.
  ShareConfig named = loopback_share(30, 3);
  named.url = "https://booth.example";
  CHECK(ShareLinks(named, 8633).base_url() == "https://booth.example");
  ShareConfig any = loopback_share(30, 3);
  any.host = "0.0.0.0";
  if (lan_address().empty()) {
    CHECK_THROWS_WITH(ShareLinks(any, 8633).base_url(), Catch::Contains("no LAN address"));
  } else {
    CHECK(ShareLinks(any, 8633).base_url() == "http://" + lan_address() + ":8633");
  }
}

TEST_CASE("share QR code: a PNG of 8 px modules that zbarimg reads back as the link", "[daemon][share]") {
  const std::string url = "http://192.168.100.200:8633/r/" + new_share_token();
  const std::string png = qr_png(url);
  REQUIRE(png.size() > 100);
  CHECK(png.substr(1, 3) == "PNG");
  if (!have_zbarimg()) {
    WARN("zbarimg is not installed (apt install zbar-tools): the QR code is not read back");
    return;
  }
  const std::string file = test::fresh_dir("qr") + "/link.png";
  test::write_text(file, png);
  int st = 0;
  const std::string out = run("zbarimg --raw -q " + file + " 2>/dev/null", &st);
  CHECK(WEXITSTATUS(st) == 0);
  CHECK(out == url + "\n");
}

TEST_CASE("share listener: the result behind its link, ranges, and nothing else on it", "[daemon][share][privacy][http]") {
  const std::string dir = test::fresh_dir("share-server");
  std::string bytes;
  for (int i = 0; i < 300000; ++i) bytes += static_cast<char>((i * 7919) & 0xff);
  const std::string video = dir + "/take-20240101-000000-1.mp4";
  test::write_text(video, bytes);
  ShareLinks::Clock::time_point now = ShareLinks::Clock::now();
  std::mutex clock_mu;
  const ShareConfig cfg = loopback_share(30, 2);
  ShareServer server(cfg);
  REQUIRE(server.port() > 0);
  ShareLinks links(cfg, server.port(), [&] {
    std::lock_guard lock(clock_mu);
    return now;
  });
  server.serve(links);
  const ShareLinks::Offer o = links.link_for("take-20240101-000000-1", video);
  const std::string path = "/r/" + o.token;
  const auto ask = [&](const std::string& method, const std::string& target, const std::string& headers = "") {
    return test::http_get_tcp(server.port(), method + " " + target + " HTTP/1.1\r\nHost: booth\r\n" + headers + "\r\n");
  };

  // Nothing but the link: no status, no kiosk, no listing, no other method.
  for (const std::string& t : {std::string("/"), std::string("/status"), std::string("/kiosk"), std::string("/kiosk/state"),
                               std::string("/kiosk/result.mp4"), std::string("/r/"), "/r/" + std::string(48, 'a'),
                               path + "/", path + "x", "/r/../r/" + o.token.substr(0, 47)}) {
    INFO(t);
    CHECK(code_of(ask("GET", t)) == 404);
  }
  for (const char* m : {"POST", "PUT", "DELETE", "OPTIONS"}) {
    INFO(m);
    CHECK(code_of(ask(m, path, "Content-Length: 0\r\n")) == 404);
  }
  // HEAD and ranges do not count; a range outside the file is 416.
  const std::string head = ask("HEAD", path);
  CHECK(code_of(head) == 200);
  CHECK(header_of(head, "Content-Length") == std::to_string(bytes.size()));
  const std::string part = ask("GET", path, "Range: bytes=1000-1999\r\n");
  CHECK(code_of(part) == 206);
  CHECK(body_of(part) == bytes.substr(1000, 1000));
  CHECK(header_of(part, "Content-Range") == "bytes 1000-1999/300000");
  CHECK(code_of(ask("GET", path, "Range: bytes=300000-\r\n")) == 416);
  CHECK(code_of(ask("GET", path, "Range: bytes=0-1,5-9\r\n")) == 416);
  CHECK(links.live("take-20240101-000000-1")->downloads_left == 2);
  // Two downloads, the bytes exact; the third is refused like any dead link.
  const std::string full = ask("GET", path);
  CHECK(code_of(full) == 200);
  CHECK(header_of(full, "Content-Type") == "video/mp4");
  CHECK(header_of(full, "Content-Disposition") == "inline; filename=\"facebooth.mp4\"");
  CHECK(header_of(full, "Cache-Control") == "no-store");
  CHECK(body_of(full) == bytes);
  CHECK(body_of(ask("GET", path, "Range: bytes=0-\r\n")) == bytes);
  const std::string third = ask("GET", path);
  CHECK(code_of(third) == 404);
  CHECK(body_of(third) == "This link has expired, or the video was deleted.\n");
  // Expiry.
  const ShareLinks::Offer e = links.link_for("take-20240101-000000-1", video);
  CHECK(code_of(ask("HEAD", "/r/" + e.token)) == 200);
  {
    std::lock_guard lock(clock_mu);
    now += 31min;
  }
  CHECK(code_of(ask("GET", "/r/" + e.token)) == 404);
  server.stop();
}

TEST_CASE("faceboothd: 'delete my video' and the share link over HTTP, the files and the record after",
          "[daemon][share][privacy][kiosk]") {
  const int port = free_port(), share_port = free_port();
  const test::Booth b = test::fixture_booth(
      "delete-share", "0.5 press\n",
      "[status]\nlisten = \"127.0.0.1:" + std::to_string(port) + "\"\n[share]\nlisten = \"127.0.0.1:" +
          std::to_string(share_port) + "\"\nexpires_min = 5\n[privacy]\nkeep_takes_h = 0\n");
  test::DaemonProcess d(b.config, b.log);
  const json done = test::wait_status(b.state, [](const json& s) { return s.value("takes_done", 0) == 1 && s["state"] == "idle"; },
                                      240 * test::time_scale(), &d);
  INFO(test::read_text(b.log));
  REQUIRE(done.value("takes_done", 0) == 1);
  const std::string result = done["last_result"];
  const std::string id = fs::path(result).stem().string();
  REQUIRE(fs::exists(result));
  // keep_takes_h = 0: the raw take and its track went with the job's end.
  CHECK_FALSE(fs::exists(b.state + "/takes/" + id + ".mp4"));
  CHECK_FALSE(fs::exists(b.state + "/takes/" + id + ".track.json"));
  const Job after_take = load_job(job_path(b.state, id));
  CHECK(after_take.take.empty());
  CHECK(after_take.output == result);

  const std::string host = "Host: 127.0.0.1:" + std::to_string(port) + "\r\n";
  const auto post = [&](const std::string& target) {
    return test::http_get_tcp(port, "POST " + target + " HTTP/1.1\r\n" + host + "X-Facebooth: 1\r\nContent-Length: 0\r\n\r\n");
  };
  const auto get = [&](const std::string& target) {
    return test::http_get_tcp(port, "GET " + target + " HTTP/1.1\r\n" + host + "\r\n");
  };
  // The link of the result on the screen (only that one).
  CHECK(code_of(post("/kiosk/share?take=take-20000101-000000-1")) == 404);
  CHECK(code_of(post("/kiosk/share?take=../" + id)) == 404);
  const std::string made = post("/kiosk/share?take=" + id);
  REQUIRE(code_of(made) == 200);
  const json link = json::parse(body_of(made));
  const std::string url = link["url"];
  CHECK(url.rfind("http://127.0.0.1:" + std::to_string(share_port) + "/r/", 0) == 0);
  CHECK(link["downloads_left"] == 5);
  CHECK(link["expires_in_s"].get<double>() == Approx(300).margin(5));
  const std::string qr = get("/kiosk/share.png?take=" + id);
  CHECK(code_of(qr) == 200);
  CHECK(header_of(qr, "Content-Type") == "image/png");
  const std::string token_path = url.substr(url.find("/r/"));
  const std::string fetched = test::http_get_tcp(share_port, "GET " + token_path + " HTTP/1.1\r\nHost: x\r\n\r\n");
  CHECK(code_of(fetched) == 200);
  CHECK(body_of(fetched) == test::read_text(result));
  CHECK(json::parse(body_of(get("/kiosk/state")))["share"]["available"] == true);

  // Delete my video: only the one on the screen, only with the page's header.
  CHECK(code_of(post("/kiosk/delete?take=take-20000101-000000-1")) == 404);
  CHECK(code_of(test::http_get_tcp(port, "POST /kiosk/delete?take=" + id + " HTTP/1.1\r\n" + host +
                                             "Content-Length: 0\r\n\r\n")) == 403);
  const std::string del = post("/kiosk/delete?take=" + id);
  CHECK(code_of(del) == 202);
  CHECK(json::parse(body_of(del))["deleting"] == id);
  // The link is dead and the result not served from the 202 on.
  CHECK(code_of(test::http_get_tcp(share_port, "GET " + token_path + " HTTP/1.1\r\nHost: x\r\n\r\n")) == 404);
  CHECK(code_of(get("/kiosk/result.mp4")) == 404);
  const json gone = test::wait_status(b.state, [&](const json& s) { return s.value("last_deleted", "") == id; },
                                      10 * test::time_scale(), &d);
  CHECK(gone["last_deleted"] == id);
  CHECK(gone["takes_deleted"] == 1);
  CHECK(gone["last_result"] == "");
  CHECK_FALSE(fs::exists(result));
  CHECK_FALSE(fs::exists(deletion_marker(b.state, id)));
  const Job rec = load_job(job_path(b.state, id));
  CHECK(rec.state == Job::State::Done);
  CHECK(rec.output.empty());
  CHECK(rec.take.empty());
  CHECK(rec.deleted_why == "visitor");
  CHECK(code_of(get("/kiosk/share.png?take=" + id)) == 404);
  CHECK(code_of(post("/kiosk/share?take=" + id)) == 404);
  CHECK(json::parse(body_of(get("/kiosk/state")))["report"].is_null());
  CHECK(d.terminate() == 0);
}
