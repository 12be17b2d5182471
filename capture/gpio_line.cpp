#include "capture/gpio_line.h"

#include <gpiod.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>

#include "capture/clock.h"
#include "capture/v4l2_device.h"  // errno_name
#include "pipeline/common/error.h"

namespace facebooth {

namespace {

int64_t timespec_us(const timespec& t) { return int64_t(t.tv_sec) * 1'000'000 + t.tv_nsec / 1000; }

class GpiodLine final : public GpioLineSource {
 public:
  GpiodLine(std::string chip, unsigned offset) : chip_name_(std::move(chip)), offset_(offset) {
    wake_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    if (wake_ < 0) throw Error(description(), "eventfd: " + errno_name(errno));
  }
  ~GpiodLine() override {
    if (line_) gpiod_line_release(line_);
    if (chip_) gpiod_chip_close(chip_);
    ::close(wake_);
  }

  std::string description() const override { return "gpio:" + chip_name_ + ":" + std::to_string(offset_); }

  void request_events(GpioBias bias) override {
    open();
    gpiod_line_request_config cfg{"facebooth", GPIOD_LINE_REQUEST_EVENT_BOTH_EDGES, bias_flags(bias)};
    if (gpiod_line_request(line_, &cfg, 0) < 0) fail_request();
  }

  int value() override {
    const int v = gpiod_line_get_value(line_);
    if (v < 0) throw Error(description(), "read value: " + errno_name(errno));
    return v;
  }

  bool wait_event(std::chrono::microseconds timeout) override {
    pollfd p[2] = {{gpiod_line_event_get_fd(line_), POLLIN | POLLPRI, 0}, {wake_, POLLIN, 0}};
    const int ms = static_cast<int>(std::chrono::ceil<std::chrono::milliseconds>(timeout).count());
    const int r = ::poll(p, 2, std::max(ms, 0));
    if (r < 0) {
      if (errno == EINTR) return false;
      throw Error(description(), "poll: " + errno_name(errno));
    }
    if (p[1].revents & POLLIN) {
      uint64_t n;
      [[maybe_unused]] const ssize_t got = ::read(wake_, &n, sizeof n);
      return false;
    }
    if (p[0].revents & (POLLERR | POLLHUP | POLLNVAL)) throw Error(description(), "GPIO chip gone (ENODEV)");
    return (p[0].revents & (POLLIN | POLLPRI)) != 0;
  }

  GpioEdge read_event() override {
    gpiod_line_event ev{};
    if (gpiod_line_event_read(line_, &ev) < 0) {
      throw Error(description(), errno == ENODEV ? "GPIO chip gone (ENODEV)" : "read event: " + errno_name(errno));
    }
    int64_t t = timespec_us(ev.ts);
    // Kernels before 5.7 stamp line events on CLOCK_REALTIME; move those onto
    // the monotonic clock (a stamp a day away from now can't be monotonic).
    timespec real{};
    ::clock_gettime(CLOCK_REALTIME, &real);
    const int64_t now = steady_now_us();
    if (std::llabs(t - now) > 86'400'000'000LL && std::llabs(t - timespec_us(real)) < 86'400'000'000LL) {
      t += now - timespec_us(real);
    }
    return {ev.event_type == GPIOD_LINE_EVENT_RISING_EDGE, t};
  }

  void interrupt() override {
    const uint64_t one = 1;
    [[maybe_unused]] const ssize_t put = ::write(wake_, &one, sizeof one);
  }

  void request_output(int initial) override {
    open();
    gpiod_line_request_config cfg{"facebooth", GPIOD_LINE_REQUEST_DIRECTION_OUTPUT, 0};
    if (gpiod_line_request(line_, &cfg, initial) < 0) fail_request();
  }

  void set_value(int v) override {
    if (gpiod_line_set_value(line_, v) < 0) {
      throw Error(description(), errno == ENODEV ? "GPIO chip gone (ENODEV)" : "set value: " + errno_name(errno));
    }
  }

 private:
  static int bias_flags(GpioBias b) {
    switch (b) {
      case GpioBias::PullUp: return GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_UP;
      case GpioBias::PullDown: return GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_DOWN;
      case GpioBias::Disabled: return GPIOD_LINE_REQUEST_FLAG_BIAS_DISABLE;
      case GpioBias::AsIs: return 0;
    }
    return 0;
  }

  void open() {
    if (line_) throw Error(description(), "line already requested");
    chip_ = gpiod_chip_open_lookup(chip_name_.c_str());
    if (!chip_) {
      throw Error(description(), errno == EACCES ? "permission denied (is the user in group 'gpio'?)"
                                                 : "no such GPIO chip (" + errno_name(errno) + ")");
    }
    line_ = gpiod_chip_get_line(chip_, offset_);
    if (!line_) {
      throw Error(description(), "no such line (the chip has " + std::to_string(gpiod_chip_num_lines(chip_)) + ")");
    }
  }

  [[noreturn]] void fail_request() {
    const int err = errno;
    line_ = nullptr;  // a failed request leaves nothing to release
    throw Error(description(), err == EBUSY ? "line busy (requested by another program?)"
                                            : "request: " + errno_name(err));
  }

  std::string chip_name_;
  unsigned offset_;
  gpiod_chip* chip_ = nullptr;
  gpiod_line* line_ = nullptr;
  int wake_ = -1;
};

}  // namespace

std::unique_ptr<GpioLineSource> make_gpiod_line(const std::string& chip, unsigned offset) {
  return std::make_unique<GpiodLine>(chip, offset);
}

}  // namespace facebooth
