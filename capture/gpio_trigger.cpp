#include "capture/gpio_trigger.h"

#include "capture/clock.h"
#include "pipeline/common/error.h"

namespace facebooth {

GpioTrigger::GpioTrigger(GpioTriggerOptions options, std::unique_ptr<GpioLineSource> line)
    : options_(std::move(options)),
      line_(line ? std::move(line) : make_gpiod_line(options_.chip, options_.offset)) {
  if (options_.debounce_ms < 0) throw Error(description(), "debounce_ms must be >= 0");
  line_->request_events(options_.bias);
  pressed_ = (line_->value() != 0) != options_.active_low;
}

GpioTrigger::~GpioTrigger() { stop(); }

void GpioTrigger::stop() {
  stopped_ = true;
  line_->interrupt();
}

void GpioTrigger::close_window() {
  window_ = false;
  if (window_pressed_ != pressed_) {
    pressed_ = window_pressed_;
    ready_.push_back({pressed_ ? TriggerEvent::Kind::Press : TriggerEvent::Kind::Release, window_start_us_});
    ignored_ += window_edges_ - 1;
  } else {
    ignored_ += window_edges_;
  }
}

void GpioTrigger::feed(const GpioEdge& e) {
  const int64_t window_us = int64_t(options_.debounce_ms) * 1000;
  // An edge at or past the window's end starts the next window.
  if (window_ && e.time_us >= window_start_us_ + window_us && window_us > 0) close_window();
  if (!window_) {
    window_ = true;
    window_start_us_ = e.time_us;
    window_edges_ = 0;
  }
  ++window_edges_;
  window_pressed_ = e.rising != options_.active_low;
  if (window_us == 0) close_window();
}

std::optional<TriggerEvent> GpioTrigger::wait(std::chrono::microseconds timeout) {
  const int64_t deadline = steady_now_us() + timeout.count();
  const int64_t window_us = int64_t(options_.debounce_ms) * 1000;
  while (!stopped_) {
    if (!ready_.empty()) {
      const TriggerEvent e = ready_.front();
      ready_.pop_front();
      return e;
    }
    const int64_t now = steady_now_us();
    if (window_ && now >= window_start_us_ + window_us) {
      // Edges stamped inside the window are in the kernel's queue by now:
      // read them all before deciding.
      while (line_->wait_event(std::chrono::microseconds(0))) feed(line_->read_event());
      if (window_ && steady_now_us() >= window_start_us_ + window_us) close_window();
      continue;
    }
    if (now >= deadline) return std::nullopt;
    const int64_t until = window_ ? std::min(deadline, window_start_us_ + window_us) : deadline;
    if (line_->wait_event(std::chrono::microseconds(until - now))) feed(line_->read_event());
  }
  return std::nullopt;
}

}  // namespace facebooth
