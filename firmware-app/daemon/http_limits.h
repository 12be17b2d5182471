// faceboothd: what one HTTP listener lets its clients cost (http_listener.h
// says how each is applied). The defaults are the kiosk screen's loopback
// listener's; share.h has the LAN listener's.
#pragma once

#include <cstddef>

namespace facebooth::daemon {

struct HttpLimits {
  int max_connections = 192;   // open at once, all peers
  int max_per_peer = 96;       // open at once from one address
  int workers = 12;            // requests served at once
  int max_waiting = 64;        // complete requests waiting for a worker
  double request_line_s = 2;   // from the connection to the end of the request line
  double head_s = 4;           // from the connection to the end of the headers
  double body_s = 1;           // after the head, for whatever else the server reads
  double write_s = 2;          // each write of the reply
  double reply_s = 30;         // the whole reply (unless unlimited_reply())
  size_t max_head_bytes = 16 * 1024;
};

}  // namespace facebooth::daemon
