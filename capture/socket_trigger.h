// facebooth capture: a local trigger for kiosks without GPIO.
//
// Contract: SocketTrigger is a Trigger (trigger.h) fed by
// - a unix stream socket at `path`: any number of clients each write lines
//   "press", "release" or "toggle" (toggle: the opposite of the last event
//   this trigger gave, starting with press); each line is answered "ok\n" or
//   "error: unknown command '<line>'\n" (a client's mistake does not break the
//   trigger). Lines up to 256 bytes; '\r' and surrounding blanks ignored.
// - SIGUSR1, when `sigusr1` is set: each signal is a press. The handler only
//   writes the time to a pipe (async-signal-safe); one SocketTrigger at a
//   time may own SIGUSR1 (the handler's pipe is process state — the one
//   global in capture/, because a signal handler can reach nothing else).
//   The previous disposition is restored by the destructor.
// Events are stamped when they arrive (a listening thread reads the socket
// all the time), not when wait() is called, and queued in order.
// - The constructor creates the socket (replacing a stale socket file at
//   `path`, refusing to replace anything else), mode 0660, so a kiosk user
//   in the daemon's group can press and nobody else can: the mode is set on
//   the socket before bind(2), so the file is never more open than 0660 under
//   any umask, then widened to exactly 0660; Error "socket:<path>: <problem>".
// - At most 16 clients at once; one more is answered "error: too many
//   clients\n" and closed.
// - stop() (any thread) wakes a wait() at once and stops listening; the
//   destructor also removes the socket file.
// - An accept/poll failure on the listening socket makes wait() throw Error.
// Spec: socket:<path>[?sigusr1=0|1] (default sigusr1=0) (parse_socket_trigger_spec).
// Thread safety: as Trigger. Cost: one thread asleep in poll(2).
#pragma once

#include <condition_variable>
#include <deque>
#include <mutex>
#include <string>
#include <thread>

#include "capture/trigger.h"

namespace facebooth {

struct SocketTriggerOptions {
  std::string path;
  bool sigusr1 = false;
};

SocketTriggerOptions parse_socket_trigger_spec(const std::string& spec);

class SocketTrigger final : public Trigger {
 public:
  explicit SocketTrigger(SocketTriggerOptions options);
  ~SocketTrigger() override;

  std::optional<TriggerEvent> wait(std::chrono::microseconds timeout) override;
  void stop() override;
  std::string description() const override { return "socket:" + options_.path; }

  // Lines received that were not commands (answered with an error).
  int64_t bad_lines() const;

 private:
  void listen_loop();
  // Handles one complete line from a client; returns the reply.
  std::string command(const std::string& line, int64_t now_us);
  void push(TriggerEvent::Kind kind, int64_t time_us);  // mu_ held

  const SocketTriggerOptions options_;
  int listen_fd_ = -1;
  int wake_fd_ = -1;    // eventfd: stop() -> listening thread
  int signal_rd_ = -1;  // the SIGUSR1 pipe's read end, when owned
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<TriggerEvent> events_;
  bool stopped_ = false;
  std::string error_;
  TriggerEvent::Kind last_ = TriggerEvent::Kind::Release;
  int64_t last_time_us_ = 0;
  int64_t bad_lines_ = 0;
  std::thread thread_;
};

}  // namespace facebooth
