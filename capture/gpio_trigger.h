// facebooth capture: the record button on a GPIO line, debounced.
//
// Contract: GpioTrigger is a Trigger (trigger.h) over one GpioLineSource
// (gpio_line.h: libgpiod by default, a FakeGpioLine in tests). The line is
// requested for both-edge events in the constructor, so a wrong chip, line or
// a busy line is an Error when the config is read, not at the first press.
// - Press = the line is active: high, or low with active_low (a button to
//   ground with a pull-up, the usual wiring).
// - Debounce: the first edge after a quiet spell opens a window of
//   debounce_ms; the edges inside it are the contacts bouncing. When the
//   window closes, the level the last edge left decides: if it differs from
//   the button's state, one event, stamped with the window's FIRST edge (the
//   kernel timestamp of the actual contact), else nothing — a press shorter
//   than debounce_ms is dropped. So an event comes debounce_ms after the
//   edge, stamped with the edge's time. debounce_ms = 0: every level change.
// - The starting state is the line's level at request time.
// - stop() wakes a wait() at once (GpioLineSource::interrupt). A chip that
//   goes away makes wait() throw Error "gpio:<chip>:<offset>: GPIO chip gone
//   (ENODEV)".
// Spec: gpio:<chip>:<offset>[?active_low=0|1&debounce_ms=N&bias=as-is|pull-up|pull-down|disabled]
//   chip: a name (gpiochip0), a path (/dev/gpiochip0), a label or a number;
//   defaults active_low=0, debounce_ms=30, bias=as-is (parse_gpio_trigger_spec).
// Thread safety: as Trigger. Cost: one syscall per edge.
#pragma once

#include <atomic>
#include <deque>
#include <memory>
#include <string>

#include "capture/gpio_line.h"
#include "capture/trigger.h"

namespace facebooth {

struct GpioTriggerOptions {
  std::string chip = "gpiochip0";
  unsigned offset = 0;
  bool active_low = false;
  int debounce_ms = 30;
  GpioBias bias = GpioBias::AsIs;
};

GpioTriggerOptions parse_gpio_trigger_spec(const std::string& spec);

class GpioTrigger final : public Trigger {
 public:
  // `line` defaults to libgpiod's line for options.chip / options.offset.
  explicit GpioTrigger(GpioTriggerOptions options, std::unique_ptr<GpioLineSource> line = nullptr);
  ~GpioTrigger() override;

  std::optional<TriggerEvent> wait(std::chrono::microseconds timeout) override;
  void stop() override;
  std::string description() const override { return line_->description(); }

  // Edges read and not turned into events (bounces, short presses).
  int64_t ignored_edges() const { return ignored_; }

 private:
  void feed(const GpioEdge& e);
  void close_window();

  const GpioTriggerOptions options_;
  std::unique_ptr<GpioLineSource> line_;
  std::atomic<bool> stopped_{false};
  bool pressed_ = false;  // the debounced state
  bool window_ = false;
  int64_t window_start_us_ = 0;
  bool window_pressed_ = false;  // what the last edge in the window left
  int64_t window_edges_ = 0;
  int64_t ignored_ = 0;
  std::deque<TriggerEvent> ready_;
};

}  // namespace facebooth
