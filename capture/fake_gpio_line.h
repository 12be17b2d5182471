// facebooth capture: a scripted GPIO line, for buttons and LEDs without a chip.
//
// Contract: FakeGpioLine is a GpioLineSource (gpio_line.h).
// - Input: `edges` (times relative to `origin_us`, the steady clock; default:
//   construction) become readable at their times, stamped with those times
//   (like kernel timestamps) — a due edge waits in a queue until read, in
//   order. `initial` is the level before the first edge. Helpers build edges:
//   press_with_bounce() makes a burst of alternating edges.
// - chip_gone_at_us >= 0: from then on wait_event/read_event/set_value throw
//   Error "<description>: GPIO chip gone (ENODEV)".
// - Output: request_output/set_value append (steady time, level) to
//   timeline(), which tests read from any thread.
// - fail_request: request_* throws Error "<description>: line busy ...".
// Thread safety: as GpioLineSource; timeline() may be read from any thread.
#pragma once

#include <condition_variable>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "capture/gpio_line.h"

namespace facebooth {

struct FakeGpioEdge {
  int64_t at_us = 0;  // after the origin
  bool rising = true;
};

struct FakeGpioScript {
  std::string chip = "fakechip0";
  unsigned offset = 0;
  int initial = 0;
  std::vector<FakeGpioEdge> edges;  // non-decreasing times
  int64_t chip_gone_at_us = -1;
  bool fail_request = false;
};

// Edges of one bouncing transition to `level` starting at `at_us`: `bounces`
// extra pairs of flips spaced `gap_us`, ending at `level`.
std::vector<FakeGpioEdge> bouncing_edge(int64_t at_us, int level, int bounces, int64_t gap_us);

class FakeGpioLine final : public GpioLineSource {
 public:
  explicit FakeGpioLine(FakeGpioScript script, std::optional<int64_t> origin_us = std::nullopt);

  void request_events(GpioBias bias) override;
  int value() override;
  bool wait_event(std::chrono::microseconds timeout) override;
  GpioEdge read_event() override;
  void interrupt() override;
  void request_output(int initial) override;
  void set_value(int value) override;
  std::string description() const override;

  int64_t origin_us() const { return origin_us_; }
  std::vector<std::pair<int64_t, int>> timeline() const;  // (steady µs, level)

 private:
  void check_gone() const;  // mu_ held

  const FakeGpioScript script_;
  const int64_t origin_us_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  size_t next_ = 0;
  int level_ = 0;
  bool interrupted_ = false;
  bool requested_ = false;
  std::vector<std::pair<int64_t, int>> timeline_;
};

}  // namespace facebooth
