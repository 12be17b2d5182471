// facebooth capture: the seam between GPIO users (button, LED) and libgpiod.
//
// Contract: a GpioLineSource is one GPIO line, used either as an edge-event
// input (request_events) or as an output (request_output), never both.
// Values are raw line levels (0/1); active-low is the user's business, so a
// fake and the real line behave the same.
// - request_events(bias): both-edge events; throws Error "<description>:
//   <problem>" (no such chip, no such line, line busy).
// - value(): the current raw level (after request_events).
// - wait_event(timeout): true when read_event() has an edge for you, false on
//   timeout or interrupt(); throws Error when the chip is gone.
// - read_event(): the oldest pending edge, stamped by the kernel on
//   CLOCK_MONOTONIC µs (the steady clock, clock.h).
// - interrupt(): from any thread, makes a wait_event() in progress (or the
//   next one) return false at once. Sticky until a wait_event consumes it.
// - request_output(initial) / set_value(v): drive the line; throw Error.
// - description(): "gpio:<chip>:<offset>".
// Thread safety: one thread makes every call except interrupt().
// The real one: libgpiod 1.6's C API (gpiod_chip_open_lookup takes a name
// "gpiochip0", a path "/dev/gpiochip0", a label or a number), poll(2) on the
// line's event fd together with an eventfd for interrupt().
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

namespace facebooth {

struct GpioEdge {
  bool rising = true;   // the line went 0 -> 1
  int64_t time_us = 0;  // kernel timestamp, steady clock
};

enum class GpioBias { AsIs, PullUp, PullDown, Disabled };

class GpioLineSource {
 public:
  virtual ~GpioLineSource() = default;
  GpioLineSource() = default;
  GpioLineSource(const GpioLineSource&) = delete;
  GpioLineSource& operator=(const GpioLineSource&) = delete;

  virtual void request_events(GpioBias bias) = 0;
  virtual int value() = 0;
  virtual bool wait_event(std::chrono::microseconds timeout) = 0;
  virtual GpioEdge read_event() = 0;
  virtual void interrupt() = 0;
  virtual void request_output(int initial) = 0;
  virtual void set_value(int value) = 0;
  virtual std::string description() const = 0;
};

// libgpiod's line `offset` on `chip`; opens nothing until a request_*.
std::unique_ptr<GpioLineSource> make_gpiod_line(const std::string& chip, unsigned offset);

}  // namespace facebooth
