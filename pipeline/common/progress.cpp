#include "pipeline/common/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace facebooth {

Progress::Progress(std::string label, int64_t total, bool quiet, Callback cb)
    : label_(std::move(label)), total_(total), quiet_(quiet), tty_(isatty(STDERR_FILENO) != 0),
      cb_(std::move(cb)) {}

Progress::~Progress() { finish(); }

void Progress::set_total(int64_t total) { total_ = total; }

double Progress::fraction() const {
  const int64_t t = total_.load();
  if (t <= 0) return 0.0;
  return std::clamp(static_cast<double>(done_.load()) / static_cast<double>(t), 0.0, 1.0);
}

void Progress::advance(int64_t n) {
  done_ += n;
  render(false);
}

void Progress::finish() {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  finished_ = true;
  if (cb_) cb_(label_, 1.0);
  if (quiet_) return;
  if (tty_) {
    std::fprintf(stderr, "\r%s: 100%% (%lld/%lld)\n", label_.c_str(),
                 static_cast<long long>(done_.load()), static_cast<long long>(total_.load()));
  } else if (last_decile_ < 10) {
    std::fprintf(stderr, "%s: 100%% (%lld/%lld)\n", label_.c_str(),
                 static_cast<long long>(done_.load()), static_cast<long long>(total_.load()));
  }
}

void Progress::render(bool force) {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  const double f = fraction();
  const auto now = std::chrono::steady_clock::now();
  if (!force && now - last_print_ < std::chrono::milliseconds(100)) return;
  last_print_ = now;
  if (cb_) cb_(label_, f);
  if (quiet_) return;
  const long long d = done_.load(), t = total_.load();
  if (tty_) {
    const int width = 30;
    const int filled = static_cast<int>(f * width);
    std::string bar(static_cast<size_t>(filled), '#');
    bar.resize(width, '.');
    std::fprintf(stderr, "\r%s [%s] %3d%% (%lld/%lld)", label_.c_str(), bar.c_str(),
                 static_cast<int>(f * 100), d, t);
    std::fflush(stderr);
  } else {
    const int decile = static_cast<int>(f * 10);
    if (decile > last_decile_) {
      last_decile_ = decile;
      std::fprintf(stderr, "%s: %d%% (%lld/%lld)\n", label_.c_str(), decile * 10, d, t);
    }
  }
}

}  // namespace facebooth
