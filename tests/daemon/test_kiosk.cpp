// faceboothd's kiosk routes (firmware-app/daemon/kiosk.h) over a real loopback
// StatusServer, with the fixture clip as a real-time fake camera; the face hint
// and the page's button (KioskTrigger). The page itself in a browser:
// tests/kiosk/test_kiosk_browser.py.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "capture/camera.h"
#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/kiosk.h"
#include "firmware-app/daemon/status_server.h"
#include "pipeline/landmarks/landmarks.h"
#include "tests/daemon/daemon_test_util.h"

using namespace facebooth;
using namespace facebooth::daemon;
using namespace std::chrono_literals;

namespace {

// A button nobody presses: wait() sleeps out its timeout (or until stop()).
class QuietTrigger final : public Trigger {
 public:
  std::optional<TriggerEvent> wait(std::chrono::microseconds timeout) override {
    std::unique_lock lock(mu_);
    cv_.wait_for(lock, timeout, [&] { return stopped_; });
    return std::nullopt;
  }
  void stop() override {
    std::lock_guard lock(mu_);
    stopped_ = true;
    cv_.notify_all();
  }
  std::string description() const override { return "quiet"; }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  bool stopped_ = false;
};

// A frontal face 200 px wide centred at (cx, cy), the nose shifted by `nose_dx` px.
Landmarks68 face(float cx, float cy, float width, float nose_dx) {
  Landmarks68 lm;
  for (int i = 0; i < 68; ++i) {
    const float a = static_cast<float>(i) / 67.0f * 6.2831853f;
    lm.pt[i] = {cx + 0.5f * width * std::cos(a), cy + 0.6f * width * std::sin(a)};
  }
  lm.pt[36] = {cx - 0.3f * width, cy - 0.1f * width};
  lm.pt[45] = {cx + 0.3f * width, cy - 0.1f * width};
  lm.pt[30] = {cx + nose_dx, cy + 0.1f * width};
  return lm;
}

// Sends `request` and reads what comes back for `how_long`, then closes (a stream never ends).
std::string read_for(int port, const std::string& request, std::chrono::milliseconds how_long) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::string out;
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
      ::send(fd, request.data(), request.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(request.size())) {
    const auto end = std::chrono::steady_clock::now() + how_long;
    char buf[65536];
    while (std::chrono::steady_clock::now() < end) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) break;
      out.append(buf, static_cast<size_t>(n));
    }
  }
  ::close(fd);
  return out;
}

std::string body_of(const std::string& r) {
  const size_t p = r.find("\r\n\r\n");
  return p == std::string::npos ? "" : r.substr(p + 4);
}
int code_of(const std::string& r) { return r.size() > 12 ? std::stoi(r.substr(9, 3)) : 0; }
std::string header_of(const std::string& r, const std::string& name) {
  const size_t p = r.find("\r\n" + name + ": ");
  if (p == std::string::npos) return "";
  const size_t s = p + 4 + name.size();
  return r.substr(s, r.find("\r\n", s) - s);
}

}  // namespace

TEST_CASE("kiosk face hint: none or step closer or face the camera or ok", "[daemon][kiosk]") {
  CHECK(face_hint(nullptr, 640) == "none");
  const Landmarks68 ok = face(320, 240, 200, 0);
  CHECK(face_hint(&ok, 640) == "ok");
  const Landmarks68 far = face(320, 240, 100, 0);  // 100 px of 640: 16 % < 18 %
  CHECK(face_hint(&far, 640) == "closer");
  const Landmarks68 turned = face(320, 240, 200, 40);  // nose 40 px off, eyes 120 apart: 33 % > 25 %
  CHECK(face_hint(&turned, 640) == "turn");
  const Landmarks68 slightly = face(320, 240, 200, 20);  // 17 %
  CHECK(face_hint(&slightly, 640) == "ok");
}

TEST_CASE("kiosk trigger: the page's presses join the configured button's", "[daemon][kiosk]") {
  KioskTrigger t(std::make_unique<QuietTrigger>());
  auto t0 = std::chrono::steady_clock::now();
  CHECK_FALSE(t.wait(150ms));
  CHECK(std::chrono::steady_clock::now() - t0 >= 150ms);
  const int64_t before = steady_now_us();
  std::thread presser([&] {
    std::this_thread::sleep_for(100ms);
    t.press();
  });
  t0 = std::chrono::steady_clock::now();
  const auto ev = t.wait(2s);
  const auto waited = std::chrono::steady_clock::now() - t0;
  presser.join();
  REQUIRE(ev);
  CHECK(ev->kind == TriggerEvent::Kind::Press);
  CHECK(ev->time_us >= before + 90000);
  CHECK(waited < 300ms);  // the inner button is asked in ≤ 50 ms slices
  CHECK_FALSE(t.wait(0us));  // one press, one event
  t.stop();
  t0 = std::chrono::steady_clock::now();
  CHECK_FALSE(t.wait(5s));
  CHECK(std::chrono::steady_clock::now() - t0 < 100ms);
}

TEST_CASE("kiosk routes: page and state and preview and thumbnails and press and target and nothing else", "[daemon][kiosk]") {
  const test::FixtureClips& clips = test::fixture_clips(320, 320, 90);
  Config cfg;
  cfg.targets = {clips.prepared};
  cfg.active_target = clips.prepared;
  cfg.output_dir = test::fresh_dir("kiosk-output");
  cfg.state_dir = test::fresh_dir("kiosk-state");
  auto camera = make_camera("file:" + clips.source + "?pace=real&loop=1");
  KioskTrigger trigger(std::make_unique<QuietTrigger>());
  LandmarkDetector detector(FACEBOOTH_DLIB_LANDMARKS);
  std::string last_result;
  Kiosk kiosk(cfg, *camera, trigger, detector, [] { return std::string("{\"state\":\"idle\"}"); },
              [&] { return last_result; });
  StatusEndpoint tcp;
  tcp.kind = StatusEndpoint::Kind::Tcp;
  tcp.port = 0;
  StatusServer server(tcp, [] { return std::string("{\"state\":\"idle\"}"); }, &kiosk);
  const std::string host = "Host: 127.0.0.1:" + std::to_string(server.port()) + "\r\n";
  const auto get = [&](const std::string& path) {
    return test::http_get_tcp(server.port(), "GET " + path + " HTTP/1.1\r\n" + host + "\r\n");
  };
  const auto post = [&](const std::string& path, bool header) {
    return test::http_get_tcp(server.port(), "POST " + path + " HTTP/1.1\r\n" + host + "Content-Length: 0\r\n" +
                                                 (header ? "X-Facebooth: 1\r\n" : "") + "\r\n");
  };

  // The page, and /status as before.
  const std::string page = get("/kiosk");
  CHECK(code_of(page) == 200);
  CHECK(header_of(page, "Content-Type").find("text/html") == 0);
  CHECK(body_of(page).find("/kiosk/preview.mjpg") != std::string::npos);
  CHECK(body_of(get("/status")) == "{\"state\":\"idle\"}\n");

  // State: one target, active, with a thumbnail that is a JPEG of 160 px width.
  nlohmann::json st = nlohmann::json::parse(body_of(get("/kiosk/state")));
  CHECK(st["status"]["state"] == "idle");
  REQUIRE(st["targets"].size() == 1);
  CHECK(st["targets"][0]["active"] == true);
  CHECK(st["targets"][0]["thumbnail"] == true);
  CHECK(st["report"].is_null());
  CHECK(st["disk"]["free_bytes"].get<double>() > 0);
  const std::string thumb = get("/kiosk/thumb/0.jpg");
  CHECK(code_of(thumb) == 200);
  CHECK(body_of(thumb).substr(0, 2) == "\xFF\xD8");
  for (const char* bad : {"/kiosk/thumb/1.jpg", "/kiosk/thumb/-1.jpg", "/kiosk/thumb/..%2f0.jpg", "/kiosk/thumb/0000.jpg",
                          "/kiosk/etc/passwd", "/kiosk/result.mp4"})
    CHECK(code_of(get(bad)) == 404);

  // The preview runs while watched: frames arrive at the clip's real-time 30 fps.
  int64_t frames0 = -1;
  for (int i = 0; i < 50; ++i) {  // the camera starts and the first frame is encoded
    frames0 = nlohmann::json::parse(body_of(get("/kiosk/state")))["preview"]["frames"];
    if (frames0 > 0) break;
    std::this_thread::sleep_for(100ms);
  }
  REQUIRE(frames0 > 0);
  // The windows below grow with time_scale() (a sanitized build encodes the
  // JPEGs several times slower); the counts they must reach do not.
  const auto window = std::chrono::milliseconds(static_cast<int64_t>(1000 * test::time_scale()));
  std::this_thread::sleep_for(window);
  st = nlohmann::json::parse(body_of(get("/kiosk/state")));
  const int64_t frames1 = st["preview"]["frames"];
  CHECK(frames1 - frames0 >= 15);  // 30 a second expected; the machine may be busy
  CHECK(st["preview"]["camera_error"] == "");
  const std::string jpg = get("/kiosk/preview.jpg");
  CHECK(code_of(jpg) == 200);
  CHECK(body_of(jpg).substr(0, 2) == "\xFF\xD8");

  // The MJPEG stream: multipart parts, each a JPEG, at the camera's rate.
  {
    const std::string stream = read_for(server.port(), "GET /kiosk/preview.mjpg HTTP/1.1\r\n" + host + "\r\n", window);
    CHECK(code_of(stream) == 200);
    CHECK(header_of(stream, "Content-Type") == "multipart/x-mixed-replace; boundary=fbframe");
    int parts = 0;
    for (size_t p = stream.find("--fbframe\r\nContent-Type: image/jpeg\r\nContent-Length: "); p != std::string::npos;
         p = stream.find("--fbframe\r\nContent-Type: image/jpeg\r\nContent-Length: ", p + 1)) {
      const size_t data = stream.find("\r\n\r\n", p) + 4;
      if (data + 2 <= stream.size()) CHECK(stream.substr(data, 2) == "\xFF\xD8");
      ++parts;
    }
    CHECK(parts >= 10);  // ~30 a second
  }

  // Pausing the camera (a take starts) stops the preview's own frames.
  kiosk.pause_camera();
  const int64_t paused0 = nlohmann::json::parse(body_of(get("/kiosk/state")))["preview"]["frames"];
  std::this_thread::sleep_for(400ms);
  CHECK(nlohmann::json::parse(body_of(get("/kiosk/state")))["preview"]["frames"] == paused0);
  kiosk.resume_camera();

  // The button: only a POST with X-Facebooth: 1 presses it.
  CHECK(code_of(get("/kiosk/press")) == 405);
  CHECK(code_of(post("/kiosk/press", false)) == 403);
  CHECK_FALSE(trigger.wait(100ms));
  CHECK(code_of(post("/kiosk/press", true)) == 202);
  const auto ev = trigger.wait(1s);
  REQUIRE(ev);
  CHECK(ev->kind == TriggerEvent::Kind::Press);

  // Targets by index only.
  CHECK(code_of(post("/kiosk/target?i=1", true)) == 400);
  CHECK(code_of(post("/kiosk/target?i=x", true)) == 400);
  CHECK(code_of(post("/kiosk/target?i=0", false)) == 403);
  CHECK(code_of(post("/kiosk/target?i=0", true)) == 200);
  CHECK(kiosk.active_target() == clips.prepared);
  CHECK(kiosk.take_length_s() == Approx(3.0).margin(0.05));  // 90 frames at 30 fps

  // The result: the status's last_result, whatever the request says.
  last_result = clips.target;
  const std::string video = get("/kiosk/result.mp4?file=/etc/passwd");
  CHECK(code_of(video) == 200);
  CHECK(header_of(video, "Content-Type") == "video/mp4");
  CHECK(body_of(video).size() == std::filesystem::file_size(clips.target));
  const std::string part = test::http_get_tcp(server.port(), "GET /kiosk/result.mp4 HTTP/1.1\r\n" + host + "Range: bytes=0-99\r\n\r\n");
  CHECK(code_of(part) == 206);
  CHECK(body_of(part).size() == 100);
  server.stop();
}

TEST_CASE("kiosk: a rebound name or another web page presses nothing, reads nothing", "[daemon][kiosk][security]") {
  const test::FixtureClips& clips = test::fixture_clips(320, 320, 90);
  Config cfg;
  cfg.targets = {clips.prepared};
  cfg.active_target = clips.prepared;
  cfg.output_dir = test::fresh_dir("kiosk-rebind-output");
  cfg.state_dir = test::fresh_dir("kiosk-rebind-state");
  auto camera = make_camera("file:" + clips.source + "?pace=real&loop=1");
  KioskTrigger trigger(std::make_unique<QuietTrigger>());
  LandmarkDetector detector(FACEBOOTH_DLIB_LANDMARKS);
  const std::string last_result = clips.target;  // a visitor's result is there to be taken
  Kiosk kiosk(cfg, *camera, trigger, detector, [] { return std::string("{\"state\":\"idle\"}"); },
              [&] { return last_result; });
  StatusEndpoint tcp;
  tcp.kind = StatusEndpoint::Kind::Tcp;
  tcp.port = 0;
  StatusServer server(tcp, [] { return std::string("{\"state\":\"idle\"}"); }, &kiosk);
  const std::string port = std::to_string(server.port());
  const auto ask = [&](const std::string& method, const std::string& path, const std::string& headers) {
    return test::http_get_tcp(server.port(), method + " " + path + " HTTP/1.1\r\n" + headers + "Content-Length: 0\r\n\r\n");
  };
  const std::string press_header = "X-Facebooth: 1\r\n";
  // DNS rebinding: the attacker's name, resolved to 127.0.0.1, is the Host.
  for (const std::string& host : {std::string("evil.example"), "evil.example:" + port, std::string("127.0.0.1")}) {
    INFO(host);
    const std::string h = "Host: " + host + "\r\n";
    CHECK(code_of(ask("POST", "/kiosk/press", h + press_header)) == 421);
    CHECK(code_of(ask("POST", "/kiosk/target?i=0", h + press_header)) == 421);
    const std::string video = ask("GET", "/kiosk/result.mp4", h);
    CHECK(code_of(video) == 421);
    CHECK(body_of(video).find("ftyp") == std::string::npos);
    CHECK(code_of(ask("GET", "/kiosk/state", h)) == 421);
    CHECK(code_of(ask("GET", "/kiosk/preview.jpg", h)) == 421);
    CHECK(code_of(ask("GET", "/status", h)) == 421);
  }
  // Another web page (right Host, its own Origin or a cross-site fetch).
  const std::string ours = "Host: 127.0.0.1:" + port + "\r\n";
  CHECK(code_of(ask("POST", "/kiosk/press", ours + "Origin: http://evil.example\r\n" + press_header)) == 403);
  CHECK(code_of(ask("POST", "/kiosk/press", ours + "Origin: null\r\n" + press_header)) == 403);
  CHECK(code_of(ask("POST", "/kiosk/press", ours + "Origin: http://127.0.0.1:1\r\n" + press_header)) == 403);
  CHECK(code_of(ask("GET", "/kiosk/result.mp4", ours + "Sec-Fetch-Site: cross-site\r\n")) == 403);
  CHECK(code_of(ask("GET", "/kiosk/preview.mjpg", ours + "Sec-Fetch-Site: same-site\r\n")) == 403);
  CHECK_FALSE(trigger.wait(300ms));  // none of them pressed the button
  // The page itself: its Origin, same-origin fetches.
  CHECK(code_of(ask("POST", "/kiosk/press", ours + "Origin: http://127.0.0.1:" + port + "\r\nSec-Fetch-Site: same-origin\r\n" +
                                              press_header)) == 202);
  CHECK(trigger.wait(1s));
  CHECK(code_of(ask("GET", "/kiosk/result.mp4", "Host: localhost:" + port + "\r\nSec-Fetch-Site: same-origin\r\n")) == 200);
  server.stop();
}

TEST_CASE("kiosk: /status answers within 1 s while 64 slow clients and 8 preview streams are open", "[daemon][kiosk][security]") {
  const test::FixtureClips& clips = test::fixture_clips(320, 320, 90);
  Config cfg;
  cfg.targets = {clips.prepared};
  cfg.active_target = clips.prepared;
  cfg.output_dir = test::fresh_dir("kiosk-slow-output");
  cfg.state_dir = test::fresh_dir("kiosk-slow-state");
  auto camera = make_camera("file:" + clips.source + "?pace=real&loop=1");
  KioskTrigger trigger(std::make_unique<QuietTrigger>());
  LandmarkDetector detector(FACEBOOTH_DLIB_LANDMARKS);
  Kiosk kiosk(cfg, *camera, trigger, detector, [] { return std::string("{\"state\":\"idle\"}"); },
              [] { return std::string(); });
  StatusEndpoint tcp;
  tcp.kind = StatusEndpoint::Kind::Tcp;
  StatusServer server(tcp, [] { return std::string("{\"state\":\"idle\"}"); }, &kiosk);
  const int port = server.port();
  const std::string host = "Host: 127.0.0.1:" + std::to_string(port) + "\r\n";
  // No Catch assertion in here: the viewers' threads call it too (Catch is not thread-safe).
  const auto connect = [&] {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      ::close(fd);
      return -1;
    }
    return fd;
  };

  // 8 streams, each read by a thread of its own (a viewer), counting JPEG parts.
  constexpr int kStreams = 8;
  std::atomic<bool> done{false};
  std::vector<std::atomic<int>> parts(kStreams);
  std::vector<std::string> first(kStreams);
  std::vector<std::thread> viewers;
  for (int i = 0; i < kStreams; ++i) {
    viewers.emplace_back([&, i] {
      const int fd = connect();
      if (fd < 0) return;  // counted as not streaming below
      const std::string rq = "GET /kiosk/preview.mjpg HTTP/1.1\r\n" + host + "\r\n";
      ::send(fd, rq.data(), rq.size(), MSG_NOSIGNAL);
      std::string seen;
      char buf[65536];
      const auto give_up = std::chrono::steady_clock::now() + 120s;  // bounded, whatever happens
      while (!done && std::chrono::steady_clock::now() < give_up) {
        pollfd p{fd, POLLIN, 0};
        if (::poll(&p, 1, 50) <= 0) continue;
        const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
        if (n <= 0) break;
        seen.append(buf, static_cast<size_t>(n));
        if (first[i].empty() && seen.size() > 64) first[i] = seen.substr(0, 64);
        size_t at = 0, count = 0;
        while ((at = seen.find("--fbframe\r\n", at)) != std::string::npos) {
          ++count;
          ++at;
        }
        parts[i] = static_cast<int>(count);
        if (seen.size() > (1 << 20)) seen.erase(0, seen.size() - 64);  // keep the count going without growing
      }
      ::close(fd);
    });
  }
  const auto all_streaming = [&] {
    for (auto& p : parts)
      if (p < 2) return false;
    return true;
  };
  for (int i = 0; i < 300 && !all_streaming(); ++i) std::this_thread::sleep_for(100ms);
  REQUIRE(all_streaming());
  for (int i = 0; i < kStreams; ++i) CHECK(code_of(first[i]) == 200);
  // A ninth stream: refused, the streams' limit.
  CHECK(code_of(test::http_get_tcp(port, "GET /kiosk/preview.mjpg HTTP/1.1\r\n" + host + "\r\n")) == 503);

  // 64 slow clients: half a request line each, then silence.
  std::vector<int> slow;
  for (int i = 0; i < 64; ++i) {
    slow.push_back(connect());
    REQUIRE(slow.back() >= 0);
    ::send(slow.back(), "GET /kiosk/sta", 14, MSG_NOSIGNAL);
  }
  std::this_thread::sleep_for(100ms);
  std::vector<int> counts0;
  for (auto& p : parts) counts0.push_back(p);
  double worst = 0;
  for (int i = 0; i < 10; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string r = test::http_get_tcp(port, "GET /status HTTP/1.1\r\n" + host + "\r\n");
    worst = std::max(worst, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    CHECK(code_of(r) == 200);
    CHECK(body_of(r) == "{\"state\":\"idle\"}\n");
  }
  const auto t1 = std::chrono::steady_clock::now();
  const std::string state = test::http_get_tcp(port, "GET /kiosk/state HTTP/1.1\r\n" + host + "\r\n");
  const double state_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  CHECK(code_of(state) == 200);
  std::printf("[kiosk] /status under 64 slow clients + 8 streams: worst of 10 %.1f ms; /kiosk/state %.1f ms\n",
              worst * 1000, state_s * 1000);
  CHECK(worst < 1.0 * test::time_scale());
  CHECK(state_s < 1.0 * test::time_scale());
  // The slow ones were held, not refused, and the streams kept streaming.
  int held = 0;
  for (int fd : slow) {
    char c;
    const ssize_t n = ::recv(fd, &c, 1, MSG_DONTWAIT | MSG_PEEK);
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) ++held;
  }
  CHECK(held == 64);
  std::this_thread::sleep_for(500ms);
  for (int i = 0; i < kStreams; ++i) CHECK(parts[i] > counts0[i]);
  done = true;
  for (auto& v : viewers) v.join();
  for (int fd : slow) ::close(fd);
  server.stop();
}
