// facebooth capture: a trigger that replays a script of button events.
//
// Contract: FakeTrigger is a Trigger (trigger.h) that delivers scripted events
// at their times. Script time 0 is `origin_us` (steady clock; default: when
// the FakeTrigger is constructed), so a test can line a script up with a
// camera's clock_origin_us(). Each event is delivered no earlier than its
// time and stamped with its scripted time, not the delivery time — like a
// GPIO edge timestamped by the kernel.
// Script syntax, one event a line:
//     <seconds after start> press|release     e.g. "0.50 press"
//   '#' starts a comment (whole line or after the event); blank lines are
//   skipped; fields are separated by spaces or tabs; seconds is a decimal
//   number >= 0 and times must not decrease. Anything else throws Error
//   "<name>:<line>: <problem>" (name: the file, or what from_string was told).
// After the last event, wait() behaves like an idle button: it times out.
// Thread safety: as Trigger (stop() from any thread wakes wait()).
// Cost: none between events; wait() sleeps on a condition variable.
#pragma once

#include <condition_variable>
#include <mutex>
#include <string>
#include <vector>

#include "capture/trigger.h"

namespace facebooth {

struct TriggerScript {
  struct Step {
    double at_s = 0;  // seconds after the trigger's origin
    TriggerEvent::Kind kind = TriggerEvent::Kind::Press;
    int line = 0;  // where it came from, for messages
  };
  std::string name;  // file name, or a label for a script given as text
  std::vector<Step> steps;
};

TriggerScript parse_trigger_script(const std::string& text, const std::string& name = "<script>");
TriggerScript load_trigger_script(const std::string& path);

class FakeTrigger final : public Trigger {
 public:
  explicit FakeTrigger(TriggerScript script, std::optional<int64_t> origin_us = std::nullopt);
  ~FakeTrigger() override;

  std::optional<TriggerEvent> wait(std::chrono::microseconds timeout) override;
  void stop() override;
  std::string description() const override { return "script:" + script_.name; }

  int64_t origin_us() const { return origin_us_; }
  // True once every scripted event has been returned (tests use it to end).
  bool finished() const;

 private:
  const TriggerScript script_;
  const int64_t origin_us_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  size_t next_ = 0;  // guarded by mu_
  bool stopped_ = false;  // guarded by mu_
};

}  // namespace facebooth
