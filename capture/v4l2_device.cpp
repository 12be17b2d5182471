#include "capture/v4l2_device.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace facebooth {

namespace {

class SystemV4l2Device final : public V4l2Device {
 public:
  ~SystemV4l2Device() override { close(); }

  int open(const std::string& path) override {
    fd_ = ::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    return fd_ < 0 ? -errno : 0;
  }

  int ioctl(unsigned long request, void* arg) override {
    int r;
    do {
      r = ::ioctl(fd_, request, arg);
    } while (r < 0 && errno == EINTR);
    return r < 0 ? -errno : r;
  }

  int mmap(size_t length, int64_t offset, void** addr) override {
    void* p = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, static_cast<off_t>(offset));
    if (p == MAP_FAILED) return -errno;
    *addr = p;
    return 0;
  }

  int munmap(void* addr, size_t length) override { return ::munmap(addr, length) < 0 ? -errno : 0; }

  int poll(std::chrono::milliseconds timeout) override {
    pollfd p{fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(timeout.count()));
    // EINTR (a signal for the daemon) is a short wait, not a failure: the
    // caller loops on its own deadline.
    if (r < 0) return errno == EINTR ? 0 : -errno;
    return r;
  }

  void close() override {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
};

}  // namespace

std::unique_ptr<V4l2Device> make_system_v4l2_device() { return std::make_unique<SystemV4l2Device>(); }

std::string errno_name(int err) {
  switch (err) {
    case ENODEV: return "ENODEV";
    case ENOENT: return "ENOENT";
    case EAGAIN: return "EAGAIN";
    case EBUSY: return "EBUSY";
    case EIO: return "EIO";
    case EINVAL: return "EINVAL";
    case EACCES: return "EACCES";
    case ENOTTY: return "ENOTTY";
    case ENOMEM: return "ENOMEM";
    case EPIPE: return "EPIPE";
    default: return "errno " + std::to_string(err);
  }
}

}  // namespace facebooth
