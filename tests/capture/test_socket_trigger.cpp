// SocketTrigger through a real unix socket client, and SIGUSR1.
#include <catch2/catch.hpp>

#include <signal.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <thread>
#include <vector>

#include "capture/socket_trigger.h"
#include "capture_test_util.h"
#include "pipeline/common/error.h"

using namespace facebooth;
using namespace facebooth::test;
using Kind = TriggerEvent::Kind;

namespace {

class Client {
 public:
  explicit Client(const std::string& path) {
    fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
    REQUIRE(::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    timeval tv{2, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~Client() { ::close(fd_); }
  void send(const std::string& text) { REQUIRE(::write(fd_, text.data(), text.size()) == ssize_t(text.size())); }
  bool try_send(const std::string& text) {  // false when the trigger has closed this connection
    return ::send(fd_, text.data(), text.size(), MSG_NOSIGNAL) == ssize_t(text.size());
  }
  std::string line() {  // one reply line, without '\n'
    std::string out;
    char c;
    while (::read(fd_, &c, 1) == 1 && c != '\n') out += c;
    return out;
  }

 private:
  int fd_ = -1;
};

std::string sock_path(const TempDir& d) { return (d.path() / "trigger.sock").string(); }

}  // namespace

TEST_CASE("A client's press / release / toggle lines become events, stamped on arrival") {
  TempDir tmp;
  SocketTrigger trig({sock_path(tmp), false});
  CHECK(trig.description() == "socket:" + sock_path(tmp));
  struct stat st{};
  REQUIRE(::stat(sock_path(tmp).c_str(), &st) == 0);
  CHECK(S_ISSOCK(st.st_mode));
  CHECK((st.st_mode & 0777) == 0660);

  Client c(sock_path(tmp));
  const int64_t before = steady_now_us();
  c.send("press\n");
  CHECK(c.line() == "ok");
  const int64_t after = steady_now_us();
  const auto p = trig.wait(1s);
  REQUIRE(p);
  CHECK(p->kind == Kind::Press);
  CHECK(p->time_us >= before);
  CHECK(p->time_us <= after);
  std::printf("[capture] socket press: stamped %.2f ms after the write, reply after %.2f ms\n",
              double(p->time_us - before) / 1000, double(after - before) / 1000);

  c.send("  release\r\ntoggle\ntoggle\n");  // blanks and CRLF are fine
  for (int i = 0; i < 3; ++i) CHECK(c.line() == "ok");
  const auto r = trig.wait(1s), t1 = trig.wait(1s), t2 = trig.wait(1s);
  REQUIRE((r && t1 && t2));
  CHECK(r->kind == Kind::Release);
  CHECK(t1->kind == Kind::Press);  // toggle after a release
  CHECK(t2->kind == Kind::Release);
  CHECK(r->time_us <= t1->time_us);
  CHECK(t1->time_us <= t2->time_us);

  c.send("pres\n");
  CHECK(c.line() == "error: unknown command 'pres'");
  CHECK(trig.bad_lines() == 1);
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_FALSE(trig.wait(50ms));
  CHECK(ms_since(t0) == Approx(50).margin(20));
}

TEST_CASE("Events sent while nobody waits are queued in order, from several clients") {
  TempDir tmp;
  SocketTrigger trig({sock_path(tmp), false});
  Client a(sock_path(tmp)), b(sock_path(tmp));
  a.send("press\n");
  CHECK(a.line() == "ok");
  b.send("release\n");
  CHECK(b.line() == "ok");
  a.send("press\n");  // a line split over two writes
  CHECK(a.line() == "ok");
  b.send("rel");
  std::this_thread::sleep_for(20ms);
  b.send("ease\n");
  CHECK(b.line() == "ok");
  std::vector<Kind> got;
  while (const auto e = trig.wait(20ms)) got.push_back(e->kind);
  CHECK(got == std::vector<Kind>{Kind::Press, Kind::Release, Kind::Press, Kind::Release});
}

TEST_CASE("stop() wakes a blocked socket wait() within 100 ms") {
  TempDir tmp;
  SocketTrigger trig({sock_path(tmp), false});
  std::thread stopper([&] {
    std::this_thread::sleep_for(50ms);
    trig.stop();
  });
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_FALSE(trig.wait(10s));
  const double ms = ms_since(t0);
  stopper.join();
  std::printf("[capture] socket stop() woke wait() after %.1f ms (stop at 50 ms)\n", ms);
  CHECK(ms >= 45);
  CHECK(ms < 100);
  CHECK_FALSE(trig.wait(10s));
  CHECK(ms_since(t0) < 110);
}

TEST_CASE("The socket file: a stale one is replaced, a live one or a plain file refused, removed at the end") {
  TempDir tmp;
  const std::string path = sock_path(tmp);
  {
    SocketTrigger first({path, false});
    CHECK_THROWS_MATCHES(SocketTrigger({path, false}), Error,
                         Catch::Message("socket:" + path + ": in use by another program"));
  }
  CHECK_FALSE(std::filesystem::exists(path));
  // A socket file left by a crash: bind a socket and close it without unlinking.
  {
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    ::close(fd);
  }
  REQUIRE(std::filesystem::exists(path));
  {
    SocketTrigger t({path, false});
    Client c(path);
    c.send("press\n");
    CHECK(c.line() == "ok");
    CHECK(t.wait(1s));
  }
  std::ofstream(path) << "not a socket";
  CHECK_THROWS_MATCHES(SocketTrigger({path, false}), Error, Catch::Message("socket:" + path + ": exists and is not a socket"));
  CHECK_THROWS_MATCHES(SocketTrigger({tmp.str() + "/no/such/dir/t.sock", false}), Error,
                       Catch::Message("socket:" + tmp.str() + "/no/such/dir/t.sock: no such folder"));
}

TEST_CASE("SIGUSR1 is a press when enabled, stamped when the signal came") {
  TempDir tmp;
  {
    SocketTrigger trig({sock_path(tmp), true});
    CHECK_THROWS_MATCHES(SocketTrigger({sock_path(tmp) + "2", true}), Error,
                         Catch::Message("socket:" + sock_path(tmp) + "2: SIGUSR1 is already taken by another trigger"));
    const int64_t before = steady_now_us();
    REQUIRE(::kill(::getpid(), SIGUSR1) == 0);
    const auto e = trig.wait(1s);
    const int64_t after = steady_now_us();
    REQUIRE(e);
    CHECK(e->kind == Kind::Press);
    CHECK(e->time_us >= before);
    CHECK(e->time_us <= after);
    std::printf("[capture] SIGUSR1 press: wait() returned %.2f ms after kill()\n", double(after - before) / 1000);
    CHECK(after - before < 50'000);
  }
  // The old disposition is back; a second owner may take it now.
  SocketTrigger again({sock_path(tmp), true});
  REQUIRE(::kill(::getpid(), SIGUSR1) == 0);
  CHECK(again.wait(1s));
}

TEST_CASE("The socket file is 0660 under any umask, set before bind(2), and at most 16 clients", "[security]") {
  TempDir tmp;
  const std::string path = sock_path(tmp);
  const auto mode_of = [](const std::string& p) {
    struct stat st{};
    REQUIRE(::lstat(p.c_str(), &st) == 0);
    REQUIRE(S_ISSOCK(st.st_mode));
    return st.st_mode & 07777;
  };
  for (const mode_t mask : {mode_t{0000}, mode_t{0027}, mode_t{0077}, mode_t{0022}}) {
    const mode_t old = ::umask(mask);
    {
      SocketTrigger trig({path, false});
      INFO("umask " << mask);
      CHECK(mode_of(path) == 0660);
    }
    ::umask(old);
    CHECK_FALSE(std::ifstream(path).good());  // removed by the destructor
  }
  // What the race-free mode rests on: bind(2) gives the file the socket's own
  // mode less the umask, so under umask 0 a socket set to 0600 first is born
  // 0600 (not 0777, as a plain bind would make it).
  {
    const mode_t old = ::umask(0);
    const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    REQUIRE(::fchmod(fd, 0600) == 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    ::umask(old);
    CHECK(mode_of(path) == 0600);
    ::close(fd);
    ::unlink(path.c_str());
  }

  SocketTrigger trig({path, false});
  std::vector<std::unique_ptr<Client>> clients;
  for (int i = 0; i < 16; ++i) {
    clients.push_back(std::make_unique<Client>(path));
    clients.back()->send("toggle\n");
    CHECK(clients.back()->line() == "ok");  // each is served, so each is counted before the next
  }
  Client extra(path);
  CHECK(extra.line() == "error: too many clients");
  clients.pop_back();  // one leaves: a newcomer is served again
  for (int tries = 0; tries < 50; ++tries) {
    Client again(path);
    again.try_send("press\n");
    const std::string reply = again.line();
    if (reply == "ok") break;
    CHECK(reply == "error: too many clients");  // the listener has not seen the hang-up yet
    std::this_thread::sleep_for(10ms);
    REQUIRE(tries < 49);
  }
  CHECK(trig.bad_lines() == 0);
}
