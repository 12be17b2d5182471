// FakeTrigger: scripted events at their times, script errors with file:line.
#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>
#include <thread>

#include "capture/fake_trigger.h"
#include "capture_test_util.h"
#include "pipeline/common/error.h"

using namespace facebooth;
using namespace facebooth::test;
using Kind = TriggerEvent::Kind;

TEST_CASE("Fake trigger delivers scripted events at their times, within 20 ms") {
  const auto script = parse_trigger_script(
      "# a take of 0.15 s, then another\n"
      "0.10 press\n"
      "0.25\trelease   # tab-separated\n"
      "\n"
      "0.40 press\n"
      "0.55 release\n");
  REQUIRE(script.steps.size() == 4);
  FakeTrigger trig(script);
  const int64_t origin = trig.origin_us();
  const double expected_s[] = {0.10, 0.25, 0.40, 0.55};
  const Kind expected_kind[] = {Kind::Press, Kind::Release, Kind::Press, Kind::Release};
  double worst_ms = 0;
  for (int i = 0; i < 4; ++i) {
    const auto e = trig.wait(1s);
    const int64_t now = steady_now_us();
    REQUIRE(e);
    CHECK(e->kind == expected_kind[i]);
    // Stamped with when the edge "happened", not when it was read.
    CHECK(e->time_us == origin + std::llround(expected_s[i] * 1e6));
    const double late_ms = double(now - e->time_us) / 1000;
    CHECK(late_ms >= 0);
    worst_ms = std::max(worst_ms, late_ms);
  }
  std::printf("[capture] fake trigger: 4 events, worst delivery %.2f ms after the scripted time\n", worst_ms);
  CHECK(worst_ms < 20);
  CHECK(trig.finished());
  // After the script, an idle button: wait() times out.
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_FALSE(trig.wait(50ms));
  CHECK(ms_since(t0) == Approx(50).margin(15));
}

TEST_CASE("Events that happened while nobody waited are queued, in order") {
  // Script time 0 was a second ago: every event is already due.
  FakeTrigger trig(parse_trigger_script("0.1 press\n0.2 release\n0.2 press\n"), steady_now_us() - 1'000'000);
  const auto t0 = std::chrono::steady_clock::now();
  const auto a = trig.wait(1s), b = trig.wait(1s), c = trig.wait(1s);
  CHECK(ms_since(t0) < 5);
  REQUIRE((a && b && c));
  CHECK(a->kind == Kind::Press);
  CHECK(b->kind == Kind::Release);
  CHECK(c->kind == Kind::Press);  // equal times are allowed, order kept
  CHECK(a->time_us < b->time_us);
  CHECK(b->time_us == c->time_us);
}

TEST_CASE("stop() from another thread wakes a waiting wait()") {
  FakeTrigger trig(parse_trigger_script("5 press\n"));
  std::thread stopper([&] {
    std::this_thread::sleep_for(50ms);
    trig.stop();
  });
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_FALSE(trig.wait(10s));
  const double ms = ms_since(t0);
  stopper.join();
  CHECK(ms == Approx(50).margin(20));
  CHECK_FALSE(trig.wait(10s));  // at once after stop
  CHECK(ms_since(t0) < 100);
}

TEST_CASE("A bad script names the file and line") {
  TempDir tmp;
  const std::string path = (tmp.path() / "events.txt").string();
  const auto message_for = [&](const std::string& text) -> std::string {
    std::ofstream(path) << text;
    try {
      load_trigger_script(path);
    } catch (const Error& e) {
      return e.what();
    }
    return "no error";
  };
  CHECK(message_for("0.5 press\n# fine\n0.6 prss\n") ==
        path + ":3: event 'prss' is neither 'press' nor 'release'");
  CHECK(message_for("half press\n") == path + ":1: time 'half' is not a number of seconds >= 0");
  CHECK(message_for("1.5s press\n") == path + ":1: time '1.5s' is not a number of seconds >= 0");
  CHECK(message_for("-1 press\n") == path + ":1: time '-1' is not a number of seconds >= 0");
  CHECK(message_for("0.5\n") == path + ":1: expected '<seconds> press|release', got '0.5'");
  CHECK(message_for("0.5 press now\n") == path + ":1: expected '<seconds> press|release', got '0.5 press now'");
  CHECK(message_for("0.62 press\n0.5 release\n") ==
        path + ":2: time 0.5 is before the previous event's 0.62 (line 1)");
  CHECK_THROWS_MATCHES(load_trigger_script(path + ".missing"), Error,
                       Catch::Message(path + ".missing: cannot open trigger script"));
  CHECK_THROWS_MATCHES(parse_trigger_script("x press", "config[trigger]"), Error,
                       Catch::Message("config[trigger]:1: time 'x' is not a number of seconds >= 0"));
}

TEST_CASE("Scripts with CRLF line ends and trailing comments parse") {
  const auto s = parse_trigger_script("0.1 press # go\r\n0.3 release\r\n");
  REQUIRE(s.steps.size() == 2);
  CHECK(s.steps[1].at_s == 0.3);
  CHECK(s.steps[1].kind == Kind::Release);
  CHECK(s.steps[1].line == 2);
}
