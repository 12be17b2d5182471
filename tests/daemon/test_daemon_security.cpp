// faceboothd security: the GET /status routes and their
// cpp-httplib server (in memory and over real sockets), the unix socket's
// mode, safe names, and job records that try to reach outside the daemon's
// folders.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/daemon.h"
#include "firmware-app/daemon/job.h"
#include "firmware-app/daemon/names.h"
#include "firmware-app/daemon/status_server.h"
#include "pipeline/common/error.h"
#include "tests/daemon/daemon_test_util.h"

using namespace facebooth;
using namespace facebooth::daemon;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

const auto kBody = [] { return std::string(R"({"state":"idle"})"); };

int connect_tcp(int port) {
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
}

// A TCP connection to 127.0.0.1:<port> from the loopback address `from`
// (each 127.x.y.z is a peer of its own to the server).
int connect_tcp_from(const char* from, int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in src{};
  src.sin_family = AF_INET;
  ::inet_pton(AF_INET, from, &src.sin_addr);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&src), sizeof src) != 0 ||
      ::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// What the server sent on `fd` within `seconds` (until it closed), and when the last byte came.
struct Heard {
  std::string bytes;
  bool closed = false;
  double at_s = -1;  // since `since`
};
Heard listen_for(int fd, double seconds, std::chrono::steady_clock::time_point since) {
  Heard h;
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  char buf[4096];
  while (std::chrono::steady_clock::now() < until) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 20) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    h.at_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
    if (n <= 0) {
      h.closed = true;
      break;
    }
    h.bytes.append(buf, static_cast<size_t>(n));
  }
  return h;
}

// Nothing to read and not closed by the server: the connection is held open.
bool held_open(int fd) {
  char c;
  const ssize_t n = ::recv(fd, &c, 1, MSG_DONTWAIT | MSG_PEEK);
  return n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK);
}

int connect_unix(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// Sends `request` (as much as the server takes), then reads the reply until
// the server closes, at most 5 s.
std::string exchange(int fd, const std::string& request) {
  REQUIRE(fd >= 0);
  size_t off = 0;
  while (off < request.size()) {
    const ssize_t n = ::send(fd, request.data() + off, request.size() - off, MSG_NOSIGNAL);
    if (n <= 0) break;  // the server stopped reading (a refused request): read its answer
    off += static_cast<size_t>(n);
  }
  std::string out;
  char buf[4096];
  const auto until = std::chrono::steady_clock::now() + 5s;
  while (std::chrono::steady_clock::now() < until) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 500) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<size_t>(n));
  }
  ::close(fd);
  return out;
}

int status_code(const std::string& response) {
  if (response.rfind("HTTP/1.1 ", 0) != 0) return -1;
  return std::atoi(response.c_str() + 9);
}

std::string body_of(const std::string& response) {
  const size_t e = response.find("\r\n\r\n");
  return e == std::string::npos ? "" : response.substr(e + 4);
}

std::string header_of(const std::string& response, const std::string& name) {
  const size_t at = response.find("\r\n" + name + ": ");
  if (at == std::string::npos || at > response.find("\r\n\r\n")) return "";
  const size_t from = at + 4 + name.size();
  return response.substr(from, response.find("\r\n", from) - from);
}

std::string many_headers(int count, int port = 8631) {
  std::string r = "GET /status HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) + "\r\n";
  for (int i = 0; i < count; ++i) r += "X-Filler-" + std::to_string(i) + ": " + std::string(40, 'a') + "\r\n";
  return r + "\r\n";
}

mode_t mode_of(const std::string& path) {
  struct stat st {};
  REQUIRE(::lstat(path.c_str(), &st) == 0);
  REQUIRE(S_ISSOCK(st.st_mode));
  return st.st_mode & 07777;
}

}  // namespace

TEST_CASE("status routes: GET/HEAD of three paths, 405 for other methods, 404 for other paths", "[daemon][http][security]") {
  int calls = 0;
  const auto body = [&] { return "{\"n\":" + std::to_string(++calls) + "}"; };
  for (const char* path : {"/status", "/status.json", "/"}) {
    for (const char* method : {"GET", "HEAD"}) {
      const HttpReply r = route_status_request(method, path, body);
      CHECK(r.status == 200);
      CHECK(r.content_type == "application/json");
      CHECK(r.body == "{\"n\":" + std::to_string(calls) + "}\n");
      CHECK(r.allow.empty());
    }
  }
  CHECK(calls == 6);
  for (const char* method : {"POST", "PUT", "DELETE", "PATCH", "OPTIONS", "TRACE", "CONNECT", "get", ""}) {
    const HttpReply r = route_status_request(method, "/status", body);
    INFO(method);
    CHECK(r.status == 405);
    CHECK(r.allow == "GET, HEAD");
  }
  for (const char* path : {"/etc/passwd", "/status/", "/status/../status", "/../status", "//status", "status", "",
                           "/STATUS", "/status.json/x", "/jobs/take-1.json", "/var/lib/facebooth/output/x.mp4"}) {
    const HttpReply r = route_status_request("GET", path, body);
    INFO(path);
    CHECK(r.status == 404);
    CHECK(r.content_type == "text/plain");
  }
  CHECK(route_status_request("GET", std::string("/status\0x", 9), body).status == 404);
  CHECK(calls == 6);  // refused requests never build the status document
}

TEST_CASE("status server in memory: httplib's parser and writer around the routes", "[daemon][http][security]") {
  const std::string ok = http_response("GET /status HTTP/1.1\r\nHost: 127.0.0.1:8631\r\n\r\n", kBody);
  CHECK(status_code(ok) == 200);
  CHECK(header_of(ok, "Content-Type") == "application/json");
  CHECK(header_of(ok, "Content-Length") == "17");
  CHECK(header_of(ok, "Connection") == "close");
  CHECK(header_of(ok, "Cache-Control") == "no-store");
  CHECK(body_of(ok) == "{\"state\":\"idle\"}\n");
  CHECK(status_code(http_response("GET /status?x=1 HTTP/1.0\r\n\r\n", kBody)) == 200);
  CHECK(status_code(http_response("GET /st%61tus HTTP/1.1\r\nHost: 127.0.0.1:8631\r\n\r\n", kBody)) == 200);  // decoded by httplib
  const std::string head = http_response("HEAD /status HTTP/1.1\r\nHost: 127.0.0.1:8631\r\n\r\n", kBody);
  CHECK(status_code(head) == 200);
  CHECK(header_of(head, "Content-Length") == "17");
  CHECK(body_of(head).empty());
  const std::string post = http_response("POST /status HTTP/1.1\r\nHost: 127.0.0.1:8631\r\nContent-Length: 5\r\n\r\nhello", kBody);
  CHECK(status_code(post) == 405);
  CHECK(header_of(post, "Allow") == "GET, HEAD");
  CHECK(status_code(http_response("GET /etc/passwd HTTP/1.1\r\nHost: 127.0.0.1:8631\r\n\r\n", kBody)) == 404);
  CHECK(status_code(http_response("GET /%2e%2e/%2e%2e/etc/passwd HTTP/1.1\r\nHost: 127.0.0.1:8631\r\n\r\n", kBody)) == 404);
  // Malformed: 400 and nothing else.
  for (const std::string& bad : std::vector<std::string>{std::string("garbage"), std::string("GET /status\r\n\r\n"),
                                std::string("BREW /status HTTP/1.1\r\n\r\n"), std::string("GET /status HTTP/1.1\r\n"),
                                std::string("\r\n\r\n"), std::string("GET\0/status HTTP/1.1\r\n\r\n", sizeof "GET\0/status HTTP/1.1\r\n\r\n" - 1)}) {
    INFO(bad);
    const std::string r = http_response(bad, kBody);
    CHECK(status_code(r) == 400);
    CHECK(body_of(r).empty());
  }
  // httplib skips a header line without a colon (lenient, and harmless here: no header is used).
  CHECK(status_code(http_response("GET /status HTTP/1.1\r\nHost: 127.0.0.1:8631\r\nno colon here\r\n\r\n", kBody)) == 200);
  // Oversized: a request line over 8 KiB (414), a header line over 8 KiB,
  // and 1.1 MB of short header lines (over the 16 KiB a request may have): 400.
  CHECK(status_code(http_response("GET /" + std::string(9000, 'a') + " HTTP/1.1\r\nHost: 127.0.0.1:8631\r\n\r\n", kBody)) == 414);
  CHECK(status_code(http_response("GET /status HTTP/1.1\r\nHost: 127.0.0.1:8631\r\nX: " + std::string(9000, 'b') + "\r\n\r\n", kBody)) == 400);
  CHECK(status_code(http_response(many_headers(20000), kBody)) == 400);
  CHECK(status_code(http_response(many_headers(100), kBody)) == 200);  // 7 KiB of headers is fine
  CHECK(http_response("", kBody).empty());
  // A status document that cannot be made is a 500 without its reason.
  const std::string err = http_response("GET /status HTTP/1.1\r\nHost: 127.0.0.1:8631\r\n\r\n", []() -> std::string { throw Error("x", "secret"); });
  CHECK(status_code(err) == 500);
  CHECK(err.find("secret") == std::string::npos);
}

TEST_CASE("status server over TCP loopback: served, refused, survives floods and silent clients", "[daemon][http][security]") {
  std::atomic<int> calls{0};
  const auto body = [&] { return "{\"n\":" + std::to_string(++calls) + "}"; };
  StatusEndpoint tcp;
  tcp.kind = StatusEndpoint::Kind::Tcp;
  tcp.port = 0;  // any free port
  StatusServer server(tcp, body);
  REQUIRE(server.port() > 0);
  const std::string host = "Host: 127.0.0.1:" + std::to_string(server.port()) + "\r\n";
  CHECK(body_of(exchange(connect_tcp(server.port()), "GET /status HTTP/1.1\r\n" + host + "\r\n")) == "{\"n\":1}\n");
  CHECK(body_of(exchange(connect_tcp(server.port()), "GET /status HTTP/1.0\r\n\r\n")) == "{\"n\":2}\n");
  CHECK(status_code(exchange(connect_tcp(server.port()), "GET /nope HTTP/1.1\r\n" + host + "\r\n")) == 404);
  CHECK(status_code(exchange(connect_tcp(server.port()), "DELETE /status HTTP/1.1\r\n" + host + "\r\n")) == 405);
  CHECK(status_code(exchange(connect_tcp(server.port()), "garbage\r\n\r\n")) == 400);
  CHECK(status_code(exchange(connect_tcp(server.port()), many_headers(20000, server.port()))) == 400);
  // One request a connection: a second one pipelined behind the first is not answered.
  const std::string two = exchange(connect_tcp(server.port()), "GET /status HTTP/1.1\r\n" + host + "\r\nGET /status HTTP/1.1\r\n" + host + "\r\n");
  CHECK(status_code(two) == 200);
  CHECK(two.find("HTTP/1.1", 8) == std::string::npos);
  CHECK(calls == 3);

  // Silent clients cost no worker: with 64 of them connected, the next
  // client is answered at once (within 1 s; the old server, 4 workers each
  // held 2 s by a silent client, gave no answer within 5 s).
  std::vector<int> idle;
  for (int i = 0; i < 64; ++i) idle.push_back(connect_tcp(server.port()));
  for (int fd : idle) REQUIRE(fd >= 0);
  const auto t0 = std::chrono::steady_clock::now();
  CHECK(status_code(exchange(connect_tcp(server.port()), "GET /status HTTP/1.1\r\n" + host + "\r\n")) == 200);
  CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 1.0 * test::time_scale());
  for (int fd : idle) ::close(fd);

  // A flood of connections, each closed at once: afterwards the server answers.
  std::vector<int> flood;
  for (int i = 0; i < 100; ++i) flood.push_back(connect_tcp(server.port()));
  for (int fd : flood) {
    if (fd >= 0) ::close(fd);
  }
  std::this_thread::sleep_for(100ms);
  std::string after;
  for (int tries = 0; tries < 30 && status_code(after) != 200; ++tries) {
    after = exchange(connect_tcp(server.port()), "GET /status HTTP/1.1\r\n" + host + "\r\n");
  }
  CHECK(status_code(after) == 200);

  const auto s0 = std::chrono::steady_clock::now();
  server.stop();
  CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - s0).count() < 3);
  CHECK(connect_tcp(server.port()) == -1);  // closed

  // Only loopback is accepted in the config.
  CHECK_THROWS_WITH(parse_status_endpoint("0.0.0.0:8631", "status.listen"), Catch::Contains("only the loopback"));
  CHECK_THROWS_WITH(parse_status_endpoint("192.168.1.2:8631", "status.listen"), Catch::Contains("only the loopback"));
  CHECK(parse_status_endpoint("localhost:8631", "status.listen").host == "127.0.0.1");
}

TEST_CASE("status server on a unix socket: mode 0660 under any umask, stale replaced, others refused", "[daemon][http][security]") {
  const std::string dir = test::fresh_dir("status-unix");
  StatusEndpoint ux;
  ux.kind = StatusEndpoint::Kind::Unix;
  ux.path = dir + "/status.sock";
  for (const mode_t mask : {mode_t{0000}, mode_t{0027}, mode_t{0077}}) {
    const mode_t old = ::umask(mask);
    {
      StatusServer us(ux, kBody);
      ::umask(old);
      INFO("umask " << mask);
      CHECK(mode_of(ux.path) == 0660);
      const std::string r = exchange(connect_unix(ux.path), "GET /status HTTP/1.1\r\n\r\n");
      CHECK(status_code(r) == 200);
      CHECK(body_of(r) == "{\"state\":\"idle\"}\n");
      CHECK(status_code(exchange(connect_unix(ux.path), "GET /x HTTP/1.1\r\n\r\n")) == 404);
      CHECK(status_code(exchange(connect_unix(ux.path), many_headers(20000))) == 400);
    }
    ::umask(old);
    CHECK_FALSE(fs::exists(ux.path));  // removed by the destructor
  }
  {
    StatusServer live(ux, kBody);
    CHECK_THROWS_WITH(StatusServer(ux, kBody), Catch::Contains("in use by another program"));
  }
  {  // a stale socket file (a crash): replaced
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, ux.path.c_str(), sizeof a.sun_path - 1);
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    ::close(fd);
    REQUIRE(fs::is_socket(ux.path));
    StatusServer us(ux, kBody);
    CHECK(status_code(exchange(connect_unix(ux.path), "GET /status HTTP/1.1\r\n\r\n")) == 200);
  }
  test::write_text(ux.path, "not a socket");
  CHECK_THROWS_WITH(StatusServer(ux, kBody), Catch::Contains("exists and is not a socket"));
  CHECK(test::read_text(ux.path) == "not a socket");
  CHECK_THROWS_WITH(parse_status_endpoint("unix:/" + std::string(120, 'x'), "status.listen"),
                    Catch::Contains("longer than 107"));
  CHECK_THROWS_WITH(parse_status_endpoint("unix:relative.sock", "status.listen"), Catch::Contains("absolute"));
}

TEST_CASE("safe names: no '/', '..', NUL, control characters, hidden files, at most 128 bytes", "[daemon][security]") {
  for (const std::string& good : std::vector<std::string>{"take-20240101-120000-1", "a", "A.b_c-9", std::string(128, 'x')}) {
    INFO(good);
    CHECK(is_safe_name(good));
  }
  for (const std::string& bad : std::vector<std::string>{std::string(), std::string("."), std::string(".."), std::string("../x"),
                                std::string("a/b"), std::string("/abs"), std::string("a\0b", 3), std::string(".hidden"),
                                std::string(129, 'x'), std::string("a b"), std::string("a\nb"), std::string("take\\x"),
                                std::string("t\xc3\xa9"), std::string("x;rm -rf"), std::string("~root")}) {
    INFO(bad);
    CHECK_FALSE(is_safe_name(bad));
  }
  CHECK_THROWS_WITH(check_safe_name("../../etc/x", "job id", "jobs"),
                    "jobs: job id '../../etc/x' is not a safe file name (contains '/')");
  CHECK_THROWS_WITH(check_safe_name("a\nb", "job id", "jobs"),
                    "jobs: job id 'a\\x0ab' is not a safe file name (only letters, digits, '.', '_' and '-' are allowed)");
}

TEST_CASE("job records: an id that is not a safe name, or not the record's own, is refused", "[daemon][security]") {
  const std::string dir = test::fresh_dir("jobs-traversal");
  Job j;
  j.id = "../../escaped";
  j.mask = "face";
  j.retime = "source";
  j.audio = "none";
  j.method = "seam";
  CHECK_THROWS_WITH(save_job(dir, j), Catch::Contains("job id '../../escaped' is not a safe file name"));
  CHECK_THROWS_WITH(job_path(dir, std::string("x\0y", 3)), Catch::Contains("contains a NUL byte"));
  CHECK_FALSE(fs::exists(fs::path(dir).parent_path() / "escaped.json"));
  CHECK_FALSE(fs::exists(fs::path(dir) / "escaped.json"));

  j.id = "take-20240101-120000-1";
  save_job(dir, j);
  CHECK(load_job(job_path(dir, j.id)).id == j.id);
  const std::string good = test::read_text(job_path(dir, j.id));
  const auto tampered = [&](const std::string& id) {
    nlohmann::json o = nlohmann::json::parse(good);
    o["id"] = id;
    return o.dump();
  };
  const std::string rec = dir + "/jobs/take-20240101-120000-2.json";
  for (const std::string& id : std::vector<std::string>{"../../../tmp/x", "/etc/passwd", "..", "", std::string("a\0b", 3), std::string(300, 'a')}) {
    test::write_text(rec, tampered(id));
    INFO(id);
    CHECK_THROWS_WITH(load_job(rec), Catch::StartsWith(rec + ": job id '") && Catch::Contains("is not a safe file name"));
  }
  test::write_text(rec, tampered("take-20240101-120000-1"));  // someone else's id: saving would overwrite that record
  CHECK_THROWS_WITH(load_job(rec), rec + ": the record's id 'take-20240101-120000-1' is not its file name");
  CHECK_THROWS_WITH(unfinished(dir), Catch::Contains("take-20240101-120000-2.json"));
}

TEST_CASE("faceboothd: an unfinished job's record cannot choose where the daemon reads and writes", "[daemon][security]") {
  const std::string dir = test::fresh_dir("foreign-paths");
  const test::FixtureClips& clips = test::fixture_clips(320, 320, 90);
  test::write_text(dir + "/presses.txt", "");
  const Config cfg = parse_config("[camera]\nspec = \"file:" + clips.source + "?pace=fast\"\n[trigger]\nspec = \"script:" +
                                      dir + "/presses.txt\"\n[targets]\nfolders = [\"" + clips.prepared +
                                      "\"]\n[paths]\noutput = \"" + dir + "/output\"\nstate = \"" + dir +
                                      "/state\"\n[replay]\naudio = \"none\"\n"
                                      "[privacy]\nkeep_takes_h = 24\n",  // the take kept, to be looked at below
                                  dir + "/faceboothd.toml");
  // Job 1: recorded, its take where the daemon puts takes, but the record
  // points the output at a file outside the output folder and the take at
  // another file. Job 2: a target that is not configured.
  fs::create_directories(dir + "/state/takes");
  fs::copy_file(clips.source, dir + "/state/takes/take-20240101-120000-1.mp4");
  test::write_text(dir + "/elsewhere/precious.mp4", "precious");
  Job a;
  a.id = "take-20240101-120000-1";
  a.state = Job::State::Recorded;
  a.take = clips.target;  // not this job's take
  a.target = clips.prepared;
  a.output = dir + "/elsewhere/precious.mp4";
  a.mask = "face";
  a.retime = "source";
  a.audio = "none";
  a.method = "seam";
  save_job(cfg.state_dir, a);
  Job b = a;
  b.id = "take-20240101-120000-2";
  b.target = dir + "/elsewhere";
  b.output = dir + "/output/take-20240101-120000-2.mp4";
  save_job(cfg.state_dir, b);

  Daemon d(cfg);
  std::atomic<bool> stop{true};  // recover, then stop at once
  CHECK(d.run(stop) == 0);
  CHECK(test::read_text(dir + "/elsewhere/precious.mp4") == "precious");
  const Job ra = load_job(job_path(cfg.state_dir, a.id));
  INFO(ra.error);
  CHECK(ra.state == Job::State::Done);
  CHECK(ra.output == dir + "/output/take-20240101-120000-1.mp4");
  CHECK(ra.take == dir + "/state/takes/take-20240101-120000-1.mp4");
  CHECK(fs::file_size(ra.output) > 1000);
  const Job rb = load_job(job_path(cfg.state_dir, b.id));
  CHECK(rb.state == Job::State::Failed);
  CHECK(rb.error == "target '" + dir + "/elsewhere' is not one of targets.folders");
  CHECK_FALSE(fs::exists(dir + "/output/take-20240101-120000-2.mp4"));
}

TEST_CASE("config: a string with a control character (TOML can escape NUL) is refused", "[daemon][security]") {
  const auto config = [](const std::string& output) {
    return "[camera]\nspec = \"file:/x.mp4\"\n[trigger]\nspec = \"script:/p.txt\"\n[targets]\nfolders = [\"/t\"]\n"
           "[paths]\noutput = \"" + output + "\"\n";
  };
  CHECK(parse_config(config("/var/lib/facebooth/output"), "f.toml").output_dir == "/var/lib/facebooth/output");
  CHECK_THROWS_WITH(parse_config(config("/var/lib/facebooth/output\\u0000/../../etc"), "f.toml"),
                    "f.toml:8: paths.output: contains a control character");
  CHECK_THROWS_WITH(parse_config(config("/out\\nput"), "f.toml"), "f.toml:8: paths.output: contains a control character");
  CHECK_THROWS_WITH(parse_config("[camera]\nspec = \"file:/x.mp4\"\n[trigger]\nspec = \"script:/p.txt\"\n[targets]\n"
                                 "folders = [\"/t\\u0000x\"]\n", "f.toml"),
                    "f.toml:6: targets.folders: contains a control character");
}

TEST_CASE("status server: Host, Origin and Sec-Fetch-Site: only the listen address's own names, only its own pages",
          "[daemon][http][security]") {
  CHECK(served_host_names(8631) == std::vector<std::string>{"127.0.0.1:8631", "localhost:8631", "[::1]:8631"});
  CHECK(served_host_names(80).size() == 6);  // port 80: also without ":80", as browsers send it
  const auto names = served_host_names(8631);
  const auto code = [&](RequestOrigin r) {
    const auto no = refuse_foreign_request(r, names);
    return no ? no->status : 0;
  };
  const auto with_host = [](const std::string& h) { return RequestOrigin{"HTTP/1.1", {h}, {}, {}}; };
  for (const char* good : {"127.0.0.1:8631", "localhost:8631", "[::1]:8631", "LocalHost:8631", " localhost:8631 "}) {
    INFO(good);
    CHECK(code(with_host(good)) == 0);
  }
  for (const char* bad : {"evil.example", "evil.example:8631", "127.0.0.1", "localhost", "127.0.0.1:8632", "localhost.:8631",
                          "127.0.0.1:8631@evil.example", "127.1:8631", "0.0.0.0:8631", "[::ffff:127.0.0.1]:8631", ""}) {
    INFO(bad);
    CHECK(code(with_host(bad)) == 421);
  }
  CHECK(code(RequestOrigin{"HTTP/1.1", {}, {}, {}}) == 400);  // HTTP/1.1 must name its host
  CHECK(code(RequestOrigin{"HTTP/1.0", {}, {}, {}}) == 0);
  CHECK(code(RequestOrigin{"HTTP/1.1", {"localhost:8631", "evil.example"}, {}, {}}) == 400);
  const auto with_origin = [](const std::vector<std::string>& o) { return RequestOrigin{"HTTP/1.1", {"localhost:8631"}, o, {}}; };
  CHECK(code(with_origin({"http://127.0.0.1:8631"})) == 0);
  CHECK(code(with_origin({"http://localhost:8631"})) == 0);  // the page opened by another of our names
  for (const char* bad : {"http://evil.example", "null", "https://127.0.0.1:8631", "http://127.0.0.1:8632", "http://127.0.0.1",
                          "127.0.0.1:8631", "http://127.0.0.1:8631/kiosk", ""}) {
    INFO(bad);
    CHECK(code(with_origin({bad})) == 403);
  }
  CHECK(code(with_origin({"http://127.0.0.1:8631", "http://evil.example"})) == 403);
  const auto with_site = [](const std::string& s) { return RequestOrigin{"HTTP/1.1", {"localhost:8631"}, {}, {s}}; };
  CHECK(code(with_site("same-origin")) == 0);
  CHECK(code(with_site("none")) == 0);
  CHECK(code(with_site("same-site")) == 403);  // e.g. a page on another loopback port
  CHECK(code(with_site("cross-site")) == 403);

  // Through httplib's parser (in memory): refused before any route runs.
  int calls = 0;
  const auto body = [&] { return "{\"n\":" + std::to_string(++calls) + "}"; };
  CHECK(status_code(http_response("GET /status HTTP/1.1\r\nHost: evil.example\r\n\r\n", body)) == 421);
  CHECK(status_code(http_response("GET /status HTTP/1.1\r\nHost: evil.example:8631\r\n\r\n", body)) == 421);
  CHECK(status_code(http_response("GET /status HTTP/1.1\r\n\r\n", body)) == 400);
  CHECK(status_code(http_response("GET /status HTTP/1.1\r\nHost: localhost:8631\r\nOrigin: http://evil.example\r\n\r\n", body)) == 403);
  CHECK(status_code(http_response("GET /status HTTP/1.1\r\nHost: localhost:8631\r\nSec-Fetch-Site: cross-site\r\n\r\n", body)) == 403);
  CHECK(calls == 0);
  CHECK(status_code(http_response("GET /status HTTP/1.1\r\nHost: localhost:8631\r\nSec-Fetch-Site: same-origin\r\n\r\n", body)) == 200);
  CHECK(status_code(http_response("GET /status HTTP/1.1\r\nHost: 127.0.0.1:9999\r\n\r\n", body, 9999)) == 200);
  CHECK(calls == 2);
}

TEST_CASE("status server: read timeouts for the request line and the headers, caps per peer and in all, refused at once",
          "[daemon][http][security]") {
  HttpLimits limits;
  limits.request_line_s = 0.5;
  limits.head_s = 1.0;
  limits.max_per_peer = 4;
  limits.max_connections = 6;
  StatusEndpoint tcp;
  tcp.kind = StatusEndpoint::Kind::Tcp;
  StatusServer server(tcp, kBody, nullptr, limits);
  int port = server.port();
  std::string request = "GET /status HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) + "\r\n\r\n";
  const double scale = test::time_scale();
  using clock = std::chrono::steady_clock;

  // Half a request line, then nothing: 408 at the request line's limit.
  {
    const int fd = connect_tcp(port);
    REQUIRE(fd >= 0);
    const auto t0 = clock::now();
    REQUIRE(::send(fd, "GET /sta", 8, MSG_NOSIGNAL) == 8);
    const Heard h = listen_for(fd, 3 * scale, t0);
    ::close(fd);
    CHECK(status_code(h.bytes) == 408);
    CHECK(h.closed);
    CHECK(h.at_s >= 0.45);
    CHECK(h.at_s < 0.5 + 1.0 * scale);
  }
  // The request line, then a header line every 0.2 s: 408 at the headers' limit.
  {
    const int fd = connect_tcp(port);
    REQUIRE(fd >= 0);
    const auto t0 = clock::now();
    REQUIRE(::send(fd, "GET /status HTTP/1.1\r\n", 22, MSG_NOSIGNAL) == 22);
    std::string got;
    for (int i = 0; i < 20 && got.empty(); ++i) {
      const std::string line = "X-Drip-" + std::to_string(i) + ": 1\r\n";
      ::send(fd, line.data(), line.size(), MSG_NOSIGNAL);
      got = listen_for(fd, 0.2, t0).bytes;
    }
    const double at = std::chrono::duration<double>(clock::now() - t0).count();
    ::close(fd);
    CHECK(status_code(got) == 408);
    CHECK(at >= 0.95);  // the request line came at once: the headers' own 1 s applied
    CHECK(at < 1.0 + 1.0 * scale);
  }
  server.stop();

  // Per peer: the fifth connection from 127.0.0.1 is refused at once, while
  // the four are held; another address is served. (Longer read timeouts
  // here: the held connections must outlast the steps below.)
  limits.request_line_s = 2;
  limits.head_s = 3;
  StatusServer capped(tcp, kBody, nullptr, limits);
  port = capped.port();
  request = "GET /status HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) + "\r\n\r\n";
  std::vector<int> mine;
  for (int i = 0; i < 4; ++i) mine.push_back(connect_tcp_from("127.0.0.1", port));
  for (int fd : mine) REQUIRE(fd >= 0);
  std::this_thread::sleep_for(50ms);  // admitted by the listener's thread
  {
    const int fd = connect_tcp_from("127.0.0.1", port);
    REQUIRE(fd >= 0);
    const auto t0 = clock::now();
    const Heard h = listen_for(fd, 2 * scale, t0);
    ::close(fd);
    CHECK(status_code(h.bytes) == 503);
    CHECK(h.bytes.find("Retry-After: 1\r\n") != std::string::npos);
    CHECK(h.closed);
    CHECK(h.at_s < 0.3 * scale);  // at once, not at a timeout
  }
  for (int fd : mine) CHECK(held_open(fd));
  CHECK(status_code(exchange(connect_tcp_from("127.0.0.2", port), request)) == 200);
  std::this_thread::sleep_for(100ms);  // that one's close seen by the listener: no longer counted
  // In all: 4 + 2 open, the seventh (a third address) refused at once.
  std::vector<int> others{connect_tcp_from("127.0.0.2", port), connect_tcp_from("127.0.0.2", port)};
  for (int fd : others) REQUIRE(fd >= 0);
  std::this_thread::sleep_for(50ms);
  {
    const int fd = connect_tcp_from("127.0.0.3", port);
    const Heard h = listen_for(fd, 2 * scale, clock::now());
    ::close(fd);
    CHECK(status_code(h.bytes) == 503);
    CHECK(h.at_s < 0.3 * scale);
  }
  // A connection closed frees its place.
  ::close(mine.back());
  mine.pop_back();
  std::string after;
  for (int tries = 0; tries < 20 && status_code(after) != 200; ++tries) {
    std::this_thread::sleep_for(20ms);
    after = exchange(connect_tcp_from("127.0.0.1", port), request);
  }
  CHECK(status_code(after) == 200);
  // The held ones, silent, time out by themselves (408 each) and free the caps.
  for (int fd : mine) CHECK(status_code(listen_for(fd, 4 * scale, clock::now()).bytes) == 408);
  for (int fd : others) CHECK(status_code(listen_for(fd, 4 * scale, clock::now()).bytes) == 408);
  for (int fd : mine) ::close(fd);
  for (int fd : others) ::close(fd);
  std::this_thread::sleep_for(50ms);
  CHECK(status_code(exchange(connect_tcp_from("127.0.0.3", port), request)) == 200);
}
