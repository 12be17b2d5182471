#include "capture/fake_gpio_line.h"

#include "capture/clock.h"
#include "pipeline/common/error.h"

namespace facebooth {

std::vector<FakeGpioEdge> bouncing_edge(int64_t at_us, int level, int bounces, int64_t gap_us) {
  std::vector<FakeGpioEdge> out;
  bool rising = level != 0;
  for (int i = 0; i < 2 * bounces + 1; ++i) {
    out.push_back({at_us + i * gap_us, rising});
    rising = !rising;
  }
  return out;
}

FakeGpioLine::FakeGpioLine(FakeGpioScript script, std::optional<int64_t> origin_us)
    : script_(std::move(script)), origin_us_(origin_us ? *origin_us : steady_now_us()), level_(script_.initial) {}

std::string FakeGpioLine::description() const {
  return "gpio:" + script_.chip + ":" + std::to_string(script_.offset);
}

void FakeGpioLine::check_gone() const {
  if (script_.chip_gone_at_us >= 0 && steady_now_us() >= origin_us_ + script_.chip_gone_at_us) {
    throw Error(description(), "GPIO chip gone (ENODEV)");
  }
}

void FakeGpioLine::request_events(GpioBias) {
  std::lock_guard<std::mutex> lock(mu_);
  if (script_.fail_request) throw Error(description(), "line busy (requested by another program?)");
  requested_ = true;
}

int FakeGpioLine::value() {
  std::lock_guard<std::mutex> lock(mu_);
  return level_;
}

bool FakeGpioLine::wait_event(std::chrono::microseconds timeout) {
  const int64_t deadline = steady_now_us() + timeout.count();
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    check_gone();
    if (interrupted_) {
      interrupted_ = false;
      return false;
    }
    const int64_t now = steady_now_us();
    int64_t wake = deadline;
    if (next_ < script_.edges.size()) {
      const int64_t due = origin_us_ + script_.edges[next_].at_us;
      if (due <= now) return true;
      wake = std::min(wake, due);
    }
    if (script_.chip_gone_at_us >= 0) wake = std::min(wake, origin_us_ + script_.chip_gone_at_us);
    if (now >= deadline) return false;
    cv_.wait_until(lock, from_steady_us(wake), [this] { return interrupted_; });
  }
}

GpioEdge FakeGpioLine::read_event() {
  std::lock_guard<std::mutex> lock(mu_);
  check_gone();
  // Like a read on the event fd: blocks until one is due; callers wait first.
  const FakeGpioEdge& e = script_.edges.at(next_++);
  level_ = e.rising ? 1 : 0;
  return {e.rising, origin_us_ + e.at_us};
}

void FakeGpioLine::interrupt() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    interrupted_ = true;
  }
  cv_.notify_all();
}

void FakeGpioLine::request_output(int initial) {
  std::lock_guard<std::mutex> lock(mu_);
  if (script_.fail_request) throw Error(description(), "line busy (requested by another program?)");
  requested_ = true;
  level_ = initial;
  timeline_.emplace_back(steady_now_us(), initial);
}

void FakeGpioLine::set_value(int value) {
  std::lock_guard<std::mutex> lock(mu_);
  check_gone();
  level_ = value;
  timeline_.emplace_back(steady_now_us(), value);
}

std::vector<std::pair<int64_t, int>> FakeGpioLine::timeline() const {
  std::lock_guard<std::mutex> lock(mu_);
  return timeline_;
}

}  // namespace facebooth
