#include "capture/status_led.h"

#include <chrono>

#include "pipeline/common/error.h"

namespace facebooth {

StatusLed::StatusLed(StatusLedOptions options, std::unique_ptr<GpioLineSource> line)
    : options_(std::move(options)), line_(line ? std::move(line) : make_gpiod_line(options_.chip, options_.offset)) {
  if (options_.blink_ms < 20) throw Error(description(), "blink_ms must be >= 20");
  line_->request_output(options_.active_low ? 1 : 0);
  thread_ = std::thread([this] { run(); });
}

StatusLed::~StatusLed() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    quit_ = true;
    mode_ = Mode::Off;
    drive(false);
  }
  cv_.notify_all();
  thread_.join();
}

void StatusLed::drive(bool lit) {
  if (!error_.empty()) return;
  try {
    line_->set_value(lit != options_.active_low ? 1 : 0);
  } catch (const Error& e) {
    error_ = e.what();
  }
}

void StatusLed::set(Mode mode) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (mode == mode_) return;
    mode_ = mode;
    if (mode == Mode::Blink) {  // lit now; the blinker toggles from here
      blink_start_ = std::chrono::steady_clock::now();
      ++blinks_;
    }
    drive(mode != Mode::Off);
  }
  cv_.notify_all();  // the blinker starts (or stops)
}

StatusLed::Mode StatusLed::mode() const {
  std::lock_guard<std::mutex> lock(mu_);
  return mode_;
}

std::string StatusLed::error() const {
  std::lock_guard<std::mutex> lock(mu_);
  return error_;
}

void StatusLed::run() {
  using Clock = std::chrono::steady_clock;
  const auto half = std::chrono::microseconds(int64_t(options_.blink_ms) * 500);
  std::unique_lock<std::mutex> lock(mu_);
  while (!quit_) {
    cv_.wait(lock, [this] { return quit_ || mode_ == Mode::Blink; });
    // set(Blink) lit the LED at blink_start_. Toggle k is due k half-periods
    // after it, counted from there, not from each wake-up, so the period
    // doesn't drift with scheduling delays; a new set(Blink) starts again.
    const Clock::time_point start = blink_start_;
    const uint64_t blink = blinks_;
    for (int64_t k = 1;; ++k) {
      if (cv_.wait_until(lock, start + k * half,
                         [&] { return quit_ || mode_ != Mode::Blink || blinks_ != blink; }))
        break;
      drive(k % 2 == 0);
    }
  }
}

}  // namespace facebooth
