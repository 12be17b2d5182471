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

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>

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
  const auto get = [&](const std::string& path) { return test::http_get_tcp(server.port(), "GET " + path + " HTTP/1.1\r\n\r\n"); };
  const auto post = [&](const std::string& path, bool header) {
    return test::http_get_tcp(server.port(), "POST " + path + " HTTP/1.1\r\nContent-Length: 0\r\n" +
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
    const std::string stream = read_for(server.port(), "GET /kiosk/preview.mjpg HTTP/1.1\r\n\r\n", window);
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
  const std::string part = test::http_get_tcp(server.port(), "GET /kiosk/result.mp4 HTTP/1.1\r\nRange: bytes=0-99\r\n\r\n");
  CHECK(code_of(part) == 206);
  CHECK(body_of(part).size() == 100);
  server.stop();
}
