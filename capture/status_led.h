// facebooth capture: the booth's status LED on a GPIO output line.
//
// Contract: StatusLed drives one GpioLineSource output (gpio_line.h) to show
// the daemon's state: Off (idle), On (recording), Blink (processing: on for
// half of `blink_ms`, off for the other half, starting with on).
// - The constructor requests the line as an output, dark; a bad line is an
//   Error then (like GpioTrigger).
// - set(mode) from any thread takes effect at once, on the caller's thread:
//   Blink lights the LED there too, so the first lit half starts however
//   busy the machine is. The later toggles run on the LED's own small
//   thread (started with the LED, asleep while not blinking), timed from
//   that start, so the owner needs no tick().
// - A line that fails (chip gone) stops the LED: error() then says why, once
//   set; set() never throws — a dead LED must not stop the booth.
// - The destructor turns the LED off (best effort) and joins the thread.
// Spec: gpio:<chip>:<offset>[?active_low=0|1&blink_ms=N] (make_status_led),
//   defaults active_low=0 (LED lit when the line is high), blink_ms=500.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "capture/gpio_line.h"

namespace facebooth {

struct StatusLedOptions {
  std::string chip = "gpiochip0";
  unsigned offset = 0;
  bool active_low = false;
  int blink_ms = 500;  // a whole period
};

StatusLedOptions parse_status_led_spec(const std::string& spec);

class StatusLed {
 public:
  enum class Mode { Off, On, Blink };

  explicit StatusLed(StatusLedOptions options, std::unique_ptr<GpioLineSource> line = nullptr);
  ~StatusLed();
  StatusLed(const StatusLed&) = delete;
  StatusLed& operator=(const StatusLed&) = delete;

  void set(Mode mode);
  Mode mode() const;
  std::string error() const;  // empty while the line works
  std::string description() const { return line_->description(); }

 private:
  void run();
  void drive(bool lit);  // mu_ held

  const StatusLedOptions options_;
  std::unique_ptr<GpioLineSource> line_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  Mode mode_ = Mode::Off;
  std::chrono::steady_clock::time_point blink_start_;  // the last set(Blink)
  uint64_t blinks_ = 0;                                 // set(Blink) calls: a new blink restarts the count
  bool quit_ = false;
  std::string error_;
  std::thread thread_;
};

std::unique_ptr<StatusLed> make_status_led(const std::string& spec);

}  // namespace facebooth
