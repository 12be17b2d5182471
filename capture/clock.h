// facebooth capture: the one clock cameras and triggers share.
//
// Contract: steady_now_us() is std::chrono::steady_clock in µs. On Linux that
// is CLOCK_MONOTONIC — the clock V4L2 buffer timestamps, libcamera's
// SensorTimestamp and GPIO line-event timestamps (kernel >= 5.7) already use,
// so a button press and a camera frame can be compared without conversion.
// Never jumps with wall-clock changes (NTP on an appliance without an RTC).
#pragma once

#include <chrono>
#include <cstdint>

namespace facebooth {

inline int64_t to_steady_us(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::microseconds>(t.time_since_epoch()).count();
}

inline std::chrono::steady_clock::time_point from_steady_us(int64_t us) {
  return std::chrono::steady_clock::time_point(std::chrono::microseconds(us));
}

inline int64_t steady_now_us() { return to_steady_us(std::chrono::steady_clock::now()); }

}  // namespace facebooth
