// facebooth capture: the trigger interface (the booth's record button).
//
// Contract:
// - A Trigger reports edges of one button as TriggerEvents: Press, Release,
//   each stamped with when the edge happened on the steady clock (clock.h),
//   not when it was read — a GPIO line event carries its kernel timestamp, so
//   a take starts at the frame the user actually pressed on, even if the
//   daemon was busy. Timestamps are non-decreasing.
// - wait(timeout) returns the next event, or nullopt after `timeout` with no
//   event, or at once after stop(). Events that happened while nobody waited
//   are queued, not lost, and come back in order.
// - Consumers must tolerate repeats (press, press): bouncing contacts and a
//   socket client that sends twice are real; the interface does not promise
//   strict alternation.
// - stop() is idempotent and never throws; afterwards wait() returns nullopt
//   at once. The destructor stops.
// - A trigger that breaks (GPIO chip gone, socket error) throws Error from
//   wait(), naming description(): unlike a camera, there is nothing to carry
//   on with.
// Thread safety: wait() from one consumer thread; stop() from any thread, and
// it wakes a wait() in progress (button waits are long, so shutdown must not
// wait for their timeout).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "capture/clock.h"

namespace facebooth {

struct TriggerEvent {
  enum class Kind { Press, Release };
  Kind kind = Kind::Press;
  int64_t time_us = 0;  // steady_now_us() of the edge
};

const char* to_string(TriggerEvent::Kind k);

class Trigger {
 public:
  virtual ~Trigger() = default;
  Trigger() = default;
  Trigger(const Trigger&) = delete;
  Trigger& operator=(const Trigger&) = delete;

  virtual std::optional<TriggerEvent> wait(std::chrono::microseconds timeout) = 0;
  virtual void stop() = 0;
  // Subject of its errors: "script:events.txt", "gpio:gpiochip0:17", "socket:<path>".
  virtual std::string description() const = 0;
};

// Builds a trigger from a config string "<kind>:<where>[?key=value&...]":
//   "script:events.txt"                             FakeTrigger (fake_trigger.h)
//   "gpio:gpiochip0:17?active_low=1&debounce_ms=30&bias=pull-up"
//                                                   GpioTrigger (gpio_trigger.h)
//   "socket:/run/facebooth/trigger.sock?sigusr1=1"  SocketTrigger (socket_trigger.h)
// Unlike a camera, a trigger takes its device at once (a GPIO line request,
// a listening socket), so a wrong line is reported when the config is read.
// Throws Error "<spec>: <problem>" (bad spec) or "<description>: <problem>".
std::unique_ptr<Trigger> make_trigger(const std::string& spec);
// Checks a trigger spec as make_trigger would read it, opening no device
// (a script: file is read and parsed): `faceboothd --check`. Throws the same Errors.
void check_trigger_spec(const std::string& spec);

}  // namespace facebooth
