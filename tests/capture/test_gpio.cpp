// GpioTrigger's debounce and active-low, StatusLed's timeline, both through
// FakeGpioLine.
#include <catch2/catch.hpp>

#include <cstdio>
#include <random>
#include <thread>

#include "capture/fake_gpio_line.h"
#include "capture/gpio_trigger.h"
#include "capture/status_led.h"
#include "capture_test_util.h"
#include "pipeline/common/error.h"

using namespace facebooth;
using namespace facebooth::test;
using Kind = TriggerEvent::Kind;

namespace {

// A trigger over a fake line whose script started `ago_us` ago (a large
// value: every edge is already due, the test runs at full speed).
struct Button {
  FakeGpioLine* line;
  std::unique_ptr<GpioTrigger> trigger;
  int64_t origin;
};

Button button(FakeGpioScript s, GpioTriggerOptions o, int64_t ago_us = 0) {
  s.offset = 17;
  const int64_t origin = steady_now_us() - ago_us;
  auto line = std::make_unique<FakeGpioLine>(std::move(s), origin);
  FakeGpioLine* raw = line.get();
  return {raw, std::make_unique<GpioTrigger>(o, std::move(line)), origin};
}

// Lends a FakeGpioLine the test keeps, so its timeline outlives the owner.
class BorrowedLine final : public GpioLineSource {
 public:
  explicit BorrowedLine(FakeGpioLine& line) : l_(line) {}
  void request_events(GpioBias bias) override { l_.request_events(bias); }
  int value() override { return l_.value(); }
  bool wait_event(std::chrono::microseconds timeout) override { return l_.wait_event(timeout); }
  GpioEdge read_event() override { return l_.read_event(); }
  void interrupt() override { l_.interrupt(); }
  void request_output(int initial) override { l_.request_output(initial); }
  void set_value(int value) override { l_.set_value(value); }
  std::string description() const override { return l_.description(); }

 private:
  FakeGpioLine& l_;
};

void append(std::vector<FakeGpioEdge>& to, const std::vector<FakeGpioEdge>& more) {
  to.insert(to.end(), more.begin(), more.end());
}

}  // namespace

TEST_CASE("A bounce burst is one press, stamped with its first edge, delivered debounce_ms later") {
  FakeGpioScript s;
  append(s.edges, bouncing_edge(100'000, 1, 3, 2'000));  // 7 edges over 12 ms
  append(s.edges, bouncing_edge(400'000, 0, 2, 3'000));  // 5 edges over 12 ms
  GpioTriggerOptions o;
  o.debounce_ms = 30;
  Button b = button(s, o);
  const auto press = b.trigger->wait(2s);
  const double press_ms = double(steady_now_us() - b.origin) / 1000;
  const auto release = b.trigger->wait(2s);
  const double release_ms = double(steady_now_us() - b.origin) / 1000;
  REQUIRE((press && release));
  CHECK(press->kind == Kind::Press);
  CHECK(press->time_us == b.origin + 100'000);
  CHECK(release->kind == Kind::Release);
  CHECK(release->time_us == b.origin + 400'000);
  std::printf("[capture] gpio debounce 30 ms: press delivered at %.1f ms (edge 100), release at %.1f ms (edge 400)\n",
              press_ms, release_ms);
  CHECK(press_ms >= 130);
  CHECK(press_ms < 150);
  CHECK(release_ms >= 430);
  CHECK(release_ms < 450);
  CHECK(b.trigger->ignored_edges() == 10);  // 12 edges, 2 events
  CHECK_FALSE(b.trigger->wait(50ms));
}

TEST_CASE("A press shorter than debounce_ms is dropped") {
  FakeGpioScript s;
  s.edges = {{100'000, true}, {110'000, false}, {300'000, true}, {360'000, false}};
  GpioTriggerOptions o;
  o.debounce_ms = 30;
  Button b = button(s, o, 10'000'000);  // all due: no waiting
  std::vector<std::pair<Kind, int64_t>> got;
  while (const auto e = b.trigger->wait(10ms)) got.emplace_back(e->kind, e->time_us - b.origin);
  CHECK(got == std::vector<std::pair<Kind, int64_t>>{{Kind::Press, 300'000}, {Kind::Release, 360'000}});
  CHECK(b.trigger->ignored_edges() == 2);
}

TEST_CASE("Active-low: the line going low is the press") {
  FakeGpioScript s;
  s.initial = 1;  // pulled up, released
  s.edges = {{50'000, false}, {250'000, true}};
  GpioTriggerOptions o;
  o.active_low = true;
  o.debounce_ms = 20;
  Button b = button(s, o, 10'000'000);
  const auto a = b.trigger->wait(1s), c = b.trigger->wait(1s);
  REQUIRE((a && c));
  CHECK(a->kind == Kind::Press);
  CHECK(a->time_us == b.origin + 50'000);
  CHECK(c->kind == Kind::Release);
  CHECK(c->time_us == b.origin + 250'000);

  // The same edges active-high: the button starts pressed (line high), so
  // the falling edge is a release.
  o.active_low = false;
  Button h = button(s, o, 10'000'000);
  const auto r = h.trigger->wait(1s);
  REQUIRE(r);
  CHECK(r->kind == Kind::Release);
}

TEST_CASE("Debounce against ground truth: random bursts, glitches and clean presses") {
  std::mt19937 rng(7);
  const int64_t debounce_us = 25'000;
  for (int trial = 0; trial < 20; ++trial) {
    FakeGpioScript s;
    std::vector<std::pair<Kind, int64_t>> expected;
    int level = 0;
    int64_t t = 50'000;
    for (int k = 0; k < 30; ++k) {
      const bool glitch = rng() % 4 == 0;  // goes and comes back within the window
      const int bounces = static_cast<int>(rng() % 5);
      const int64_t gap = 500 + rng() % 2'000;  // burst shorter than 2*4*2.5 = 20 ms < 25 ms
      if (glitch) {
        std::vector<FakeGpioEdge> e = bouncing_edge(t, 1 - level, bounces, gap);
        e.push_back({e.back().at_us + gap, level != 0});
        append(s.edges, e);
      } else {
        level = 1 - level;
        append(s.edges, bouncing_edge(t, level, bounces, gap));
        expected.emplace_back(level ? Kind::Press : Kind::Release, t);
      }
      t = s.edges.back().at_us + debounce_us + 1'000 + rng() % 50'000;  // quiet spell
    }
    GpioTriggerOptions o;
    o.debounce_ms = 25;
    Button b = button(s, o, 100'000'000);
    std::vector<std::pair<Kind, int64_t>> got;
    while (const auto e = b.trigger->wait(5ms)) got.emplace_back(e->kind, e->time_us - b.origin);
    CHECK(got == expected);
  }
}

TEST_CASE("debounce_ms=0 reports every level change") {
  FakeGpioScript s;
  s.edges = bouncing_edge(1'000, 1, 2, 100);  // up, down, up, down, up
  GpioTriggerOptions o;
  o.debounce_ms = 0;
  Button b = button(s, o, 10'000'000);
  int presses = 0, releases = 0;
  while (const auto e = b.trigger->wait(5ms)) (e->kind == Kind::Press ? presses : releases)++;
  CHECK(presses == 3);
  CHECK(releases == 2);
}

TEST_CASE("A chip that goes away makes wait() throw, naming the line") {
  FakeGpioScript s;
  s.chip = "gpiochip4";
  s.chip_gone_at_us = 60'000;
  Button b = button(s, {});
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_THROWS_MATCHES(b.trigger->wait(5s), Error, Catch::Message("gpio:gpiochip4:17: GPIO chip gone (ENODEV)"));
  CHECK(ms_since(t0) == Approx(60).margin(20));
  FakeGpioScript busy;
  busy.fail_request = true;
  CHECK_THROWS_MATCHES(button(busy, {}), Error,
                       Catch::Message("gpio:fakechip0:17: line busy (requested by another program?)"));
}

TEST_CASE("stop() from another thread wakes a GPIO wait() within 100 ms") {
  Button b = button({}, {});
  std::thread stopper([&] {
    std::this_thread::sleep_for(50ms);
    b.trigger->stop();
  });
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_FALSE(b.trigger->wait(10s));
  const double ms = ms_since(t0);
  stopper.join();
  std::printf("[capture] gpio stop() woke wait() after %.1f ms (stop at 50 ms)\n", ms);
  CHECK(ms == Approx(50).margin(40));
  CHECK_FALSE(b.trigger->wait(10s));  // at once after stop
  CHECK(ms_since(t0) < 100);
}

TEST_CASE("The status LED blinks with its period, and is on, off, and off at the end") {
  FakeGpioLine line{FakeGpioScript{}};
  FakeGpioLine* raw = &line;
  StatusLedOptions o;
  o.blink_ms = 100;
  {
    StatusLed led(o, std::make_unique<BorrowedLine>(line));
    led.set(StatusLed::Mode::On);
    std::this_thread::sleep_for(30ms);
    const int64_t blink_from = steady_now_us();
    led.set(StatusLed::Mode::Blink);
    std::this_thread::sleep_for(1020ms);
    led.set(StatusLed::Mode::Off);
    const auto tl = raw->timeline();
    // request (dark), on, then the blink: lit, dark, lit, ... from blink_from.
    REQUIRE(tl.size() >= 4);
    CHECK(tl[0].second == 0);
    CHECK(tl[1].second == 1);
    std::vector<std::pair<int64_t, int>> blink;
    for (const auto& e : tl) {
      if (e.first >= blink_from) blink.push_back(e);
    }
    // The last change is set(Off); the ones before it are the blinker's.
    REQUIRE(blink.size() >= 12);
    const std::vector<std::pair<int64_t, int>> toggles(blink.begin(), blink.end() - 1);
    double worst_ms = 0;
    for (size_t k = 0; k < toggles.size(); ++k) {
      CHECK(toggles[k].second == (k % 2 == 0 ? 1 : 0));  // starts lit
      // Toggle k is due at the blink's start + k * 50 ms.
      const double off_ms = double(toggles[k].first - toggles[0].first) / 1000 - 50.0 * double(k);
      worst_ms = std::max(worst_ms, std::abs(off_ms));
    }
    const double mean_ms = double(toggles.back().first - toggles[0].first) / 1000 / double(toggles.size() - 1);
    std::printf("[capture] LED blink 100 ms: %zu toggles in 1.02 s, mean half-period %.2f ms, worst drift %.2f ms\n",
                toggles.size(), mean_ms, worst_ms);
    CHECK(toggles[0].first - blink_from < 10'000);  // starts at once
    CHECK(toggles.size() >= 20);
    CHECK(toggles.size() <= 22);
    CHECK(mean_ms == Approx(50).margin(2));
    CHECK(worst_ms < 15);
    CHECK(tl.back().second == 0);
    CHECK(led.error().empty());
  }
  CHECK(raw->timeline().back().second == 0);  // destructor: dark
}

TEST_CASE("An active-low LED inverts the line, a dead chip makes error() say so, not set() throw") {
  FakeGpioScript s;
  s.chip_gone_at_us = 50'000;
  auto line = std::make_unique<FakeGpioLine>(s);
  FakeGpioLine* raw = line.get();
  StatusLedOptions o;
  o.active_low = true;
  StatusLed led(o, std::move(line));
  CHECK(raw->timeline().back().second == 1);  // dark = high
  led.set(StatusLed::Mode::On);
  CHECK(raw->timeline().back().second == 0);
  std::this_thread::sleep_for(60ms);
  CHECK_NOTHROW(led.set(StatusLed::Mode::Off));
  CHECK(led.error() == "gpio:fakechip0:0: GPIO chip gone (ENODEV)");
  CHECK(raw->timeline().size() == 2);
}
