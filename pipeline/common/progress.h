// facebooth common: progress reporting for long jobs.
//
// Contract: a Progress is told the total amount of work and then advanced.
// It renders a one-line bar on stderr when stderr is a terminal and plain
// "label: 40% (120/300)" lines at most every 10 % otherwise (logs, CI), and it
// forwards every update to an optional callback (the daemon's status file).
// quiet=true prints nothing but still calls the callback.
// Thread-safe: advance() may be called from worker threads.
// Cost: one atomic add per advance; printing is rate-limited to ~10 Hz.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>

namespace facebooth {

class Progress {
 public:
  using Callback = std::function<void(const std::string& label, double fraction)>;

  Progress(std::string label, int64_t total, bool quiet = false, Callback cb = {});
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void advance(int64_t n = 1);
  void set_total(int64_t total);
  void finish();
  double fraction() const;

 private:
  void render(bool force);

  std::string label_;
  std::atomic<int64_t> done_{0};
  std::atomic<int64_t> total_;
  bool quiet_;
  bool tty_;
  Callback cb_;
  std::mutex mu_;
  std::chrono::steady_clock::time_point last_print_{};
  int last_decile_ = -1;
  bool finished_ = false;
};

}  // namespace facebooth
