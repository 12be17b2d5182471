// faceboothd: the daemon's status — state machine position, progress, results.
//
// Contract: StatusBoard holds one Status and publishes every change
//   - to <state>/status.json (atomic write; progress-only changes at most
//     every 200 ms, state changes always),
//   - to systemd: sd_notify "STATUS=<one line>" (a no-op outside systemd),
//   - to stderr as one line per state change, result, error and warning
//     ("faceboothd: state recording: take-… (10.0 s)") — under systemd a
//     native journal entry instead, with PRIORITY and TAKE_ID (journal.h),
//   - to whoever calls json() (the GET /status server).
// `last_deleted`/`takes_deleted` and `last_purge`/`purged_files` say what the
// privacy rules deleted (retention.h).
// `history` keeps the last 32 state changes (state + time) so a reader that
// polls slowly still sees every transition.
// States: starting, idle, recording, processing, error (camera failed, no
// face, trigger broken; the daemon goes back to idle after a failed take and
// stays in error only while it cannot serve at all, e.g. a missing target).
// Thread safety: every member may be called from any thread.
#pragma once

#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace facebooth::daemon {

struct Status {
  std::string state = "starting";
  std::string detail;        // what it is doing, one line
  std::string take;          // current take id
  std::string stage;         // replay stage while processing
  double progress = 0;       // 0..1 of the current state (recording: time; processing: replay)
  double countdown_s = 0;    // recording: seconds left in the take
  std::string last_result;   // path of the last output
  std::string last_error;    // one line
  int64_t takes_done = 0, takes_failed = 0;
  // Privacy (retention.h): the last take deleted at its visitor's request,
  // how many were, when the retention purge last ran, the files it removed.
  std::string last_deleted;
  int64_t takes_deleted = 0;
  std::string last_purge;    // ISO 8601; "" before the first
  int64_t purged_files = 0;  // since the daemon started
};

class StatusBoard {
 public:
  explicit StatusBoard(std::string state_dir);

  void set_state(const std::string& state, const std::string& detail, const std::string& take = "");
  void set_progress(double progress, const std::string& stage = "", double countdown_s = -1);
  void result(const std::string& output);  // a take finished: last_result, takes_done++
  void error(const std::string& message);  // last_error, takes_failed++ (state unchanged)
  // A visitor's take deleted: last_deleted, takes_deleted++; last_result is
  // cleared when it was that take's.
  void deleted(const std::string& id, const std::string& result_path);
  // A purge ran: last_purge, purged_files += files; last_result cleared when it was removed.
  void purged(int files, const std::vector<std::string>& results_removed);
  Status get() const;
  std::string json() const;  // the status document (docs/daemon.md)

 private:
  nlohmann::json to_json_locked() const;
  void publish_locked(bool state_changed);

  const std::string file_;
  mutable std::mutex mu_;
  Status s_;
  std::deque<nlohmann::json> history_;
  int64_t last_write_us_ = 0;
};

}  // namespace facebooth::daemon
