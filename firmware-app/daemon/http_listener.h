// faceboothd: the sockets under the HTTP servers (status_server.h, share.h) —
// listening, admitting connections, and reading each request's head without
// holding a worker, so that slow or many clients cannot starve the booth's
// screen or its monitoring.
//
// Contract:
// - listen_tcp(host, port) binds an IPv4 listening socket (SO_REUSEADDR,
//   never SO_REUSEPORT: no other process of our user can share the port);
//   port 0 picks a free one (bound_port()). listen_unix(path, mode) binds a
//   unix socket whose mode is set before bind(2) (fchmod), so the file never
//   exists more open than `mode` under any umask, then widened to exactly
//   `mode`. Both throw Error(subject, "cannot bind (<why>)").
// - HttpListener(fd, limits, serve) owns the listening socket. One thread
//   accepts and reads every connection's request head (the request line and
//   the headers, up to the blank line) with poll(2): a client that sends
//   slowly costs a socket and a buffer (≤ max_head_bytes), never a worker.
//     * Admission, at accept: more than max_connections open in all, or
//       max_per_peer from one address (each 127.x.y.z is its own; every
//       unix-socket client is the one peer "unix"), and the new connection
//       gets "503 Service Unavailable" (Retry-After: 1) at once and is closed.
//       A connection counts until it is closed.
//     * Read timeouts: the request line must be in within request_line_s of
//       the connection, the whole head within head_s: else "408 Request
//       Timeout" and closed.
//     * A head over max_head_bytes is handed on as it is (httplib then
//       answers 414 or 400).
//   A complete head goes to one of `workers` threads: serve(connection) reads
//   what it needs (the head first, then the socket: ≤ max_head_bytes in all,
//   within body_s) and writes its reply (each write within write_s, the whole
//   reply within reply_s unless the serve function calls
//   connection.unlimited_reply(), as a preview stream does). More than
//   max_waiting complete requests waiting for a worker: 503 at once.
//   After serve, the listener ends the reply (shutdown) and reads what the
//   client still sends for ≤ 1 s before it closes, on its own thread (closing
//   with unread bytes would reset the connection and could destroy the reply).
// - stop(): closes the listening socket, closes connections not yet served,
//   and waits for the workers' replies in progress (each write ≤ write_s).
//   The destructor stops.
// Thread safety: serve runs on the worker threads, several at once.
#pragma once

#include <httplib.h>
#include <sys/types.h>

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "firmware-app/daemon/http_limits.h"

namespace facebooth::daemon {

// Listening sockets (see above); the caller owns the descriptor.
int listen_tcp(const std::string& host, int port, const std::string& subject);
int listen_unix(const std::string& path, mode_t mode, const std::string& subject);
int bound_port(int fd);

// One admitted connection with its request head: what httplib's parser reads
// and its writer writes (httplib::Stream), under the limits above.
class HttpConnection final : public httplib::Stream {
 public:
  HttpConnection(int fd, std::string head, std::string peer, const HttpLimits& limits);
  bool is_readable() const override;
  bool is_writable() const override;
  ssize_t read(char* ptr, size_t size) override;
  ssize_t write(const char* ptr, size_t size) override;
  void get_remote_ip_and_port(std::string& ip, int& port) const override;
  void get_local_ip_and_port(std::string& ip, int& port) const override;
  socket_t socket() const override { return fd_; }

  const std::string& peer() const { return peer_; }
  void unlimited_reply();  // a stream: no bound on the whole reply's time (each write still write_s)

 private:
  using Clock = std::chrono::steady_clock;
  bool wait(short events, Clock::time_point deadline) const;
  Clock::time_point write_deadline() const;
  int fd_;
  std::string head_, peer_;
  size_t head_pos_ = 0, read_ = 0, max_bytes_;
  Clock::time_point read_deadline_, reply_deadline_;
  Clock::duration write_time_;
};

class HttpListener {
 public:
  using Serve = std::function<void(HttpConnection&)>;
  HttpListener(int listen_fd, HttpLimits limits, Serve serve);
  ~HttpListener();
  HttpListener(const HttpListener&) = delete;
  HttpListener& operator=(const HttpListener&) = delete;
  void stop();

 private:
  using Clock = std::chrono::steady_clock;
  struct Pending {
    int fd;
    std::string peer;
    Clock::time_point since;
    bool line = false;       // the request line is in
    bool lingering = false;  // served: reading the rest until the client closes
    std::string head;
    size_t drained = 0;      // lingering: bytes read and dropped
  };
  struct Ready {
    int fd;
    std::string peer;
    std::string head;
  };
  void gate();
  void work();
  void accept_all(Clock::time_point now);
  bool read_head(Pending& p);  // false: the connection is done with (closed or handed on)
  void close_counted(int fd, const std::string& peer);
  void refuse(int fd, const std::string& peer, const char* reply);  // answers, closes, uncounts
  void wake();

  int listen_fd_;
  HttpLimits limits_;
  Serve serve_;
  int wake_[2] = {-1, -1};
  std::vector<Pending> pending_;  // the gate thread's
  Clock::time_point accept_paused_until_{};
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Ready> ready_;
  std::vector<Pending> served_;  // workers -> gate: to linger and close
  int open_ = 0;
  std::map<std::string, int> per_peer_;
  bool quit_ = false;
  std::thread gate_;
  std::vector<std::thread> workers_;
};

}  // namespace facebooth::daemon
