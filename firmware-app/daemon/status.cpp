// faceboothd status: one Status, published to a file, systemd and stderr (status.h).
#include "firmware-app/daemon/status.h"

#include <syslog.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "firmware-app/daemon/job.h"
#include "firmware-app/daemon/journal.h"
#include "pipeline/common/atomic_file.h"

namespace facebooth::daemon {

namespace {
int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

StatusBoard::StatusBoard(std::string state_dir) : file_((std::filesystem::path(state_dir) / "status.json").string()) {
  std::filesystem::create_directories(state_dir);
}

void StatusBoard::set_state(const std::string& state, const std::string& detail, const std::string& take) {
  std::lock_guard lock(mu_);
  const bool changed = state != s_.state || take != s_.take;
  s_.state = state;
  s_.detail = detail;
  s_.take = take;
  s_.stage.clear();
  s_.progress = 0;
  s_.countdown_s = 0;
  log_line(state == "error" ? LOG_ERR : LOG_INFO, take, "state " + state + (detail.empty() ? "" : ": " + detail));
  if (changed || history_.empty()) {
    history_.push_back({{"state", state}, {"take", take}, {"time", now_iso8601()}});
    while (history_.size() > 32) history_.pop_front();
  }
  publish_locked(true);
}

void StatusBoard::set_progress(double progress, const std::string& stage, double countdown_s) {
  std::lock_guard lock(mu_);
  s_.progress = progress;
  if (!stage.empty()) s_.stage = stage;
  if (countdown_s >= 0) s_.countdown_s = countdown_s;
  publish_locked(false);
}

void StatusBoard::result(const std::string& output) {
  std::lock_guard lock(mu_);
  s_.last_result = output;
  ++s_.takes_done;
  log_line(LOG_INFO, s_.take, "result " + output);
  publish_locked(true);
}

void StatusBoard::error(const std::string& message) {
  std::lock_guard lock(mu_);
  s_.last_error = message;
  ++s_.takes_failed;
  log_line(LOG_ERR, s_.take, "error: " + message);
  publish_locked(true);
}

void StatusBoard::deleted(const std::string& id, const std::string& result_path) {
  std::lock_guard lock(mu_);
  s_.last_deleted = id;
  ++s_.takes_deleted;
  if (!s_.last_result.empty() && s_.last_result == result_path) s_.last_result.clear();
  log_line(LOG_INFO, id, "deleted at the visitor's request: the take, its track and the result");
  publish_locked(true);
}

void StatusBoard::purged(int files, const std::vector<std::string>& results_removed) {
  std::lock_guard lock(mu_);
  s_.last_purge = now_iso8601();
  s_.purged_files += files;
  for (const auto& r : results_removed) {
    if (r == s_.last_result) s_.last_result.clear();
  }
  if (files > 0) {
    log_line(LOG_INFO, "", "retention: " + std::to_string(files) + " file" + (files == 1 ? "" : "s") + " deleted");
    publish_locked(true);
  }
}

Status StatusBoard::get() const {
  std::lock_guard lock(mu_);
  return s_;
}

nlohmann::json StatusBoard::to_json_locked() const {
  return {{"state", s_.state},
          {"detail", s_.detail},
          {"take", s_.take},
          {"stage", s_.stage},
          {"progress", s_.progress},
          {"countdown_s", s_.countdown_s},
          {"last_result", s_.last_result},
          {"last_error", s_.last_error},
          {"takes_done", s_.takes_done},
          {"takes_failed", s_.takes_failed},
          {"last_deleted", s_.last_deleted},
          {"takes_deleted", s_.takes_deleted},
          {"last_purge", s_.last_purge},
          {"purged_files", s_.purged_files},
          {"pid", static_cast<int64_t>(getpid())},
          {"history", nlohmann::json(history_)}};
}

std::string StatusBoard::json() const {
  std::lock_guard lock(mu_);
  return to_json_locked().dump();
}

void StatusBoard::publish_locked(bool state_changed) {
  const int64_t t = now_us();
  if (!state_changed && t - last_write_us_ < 200000) return;
  last_write_us_ = t;
  try {
    write_file_atomically(file_, to_json_locked().dump(2) + "\n");
  } catch (const std::exception& e) {
    // A full disk must not stop the booth; say so once per change.
    log_line(LOG_WARNING, s_.take, std::string("warning: ") + e.what());
  }
  std::string line = "STATUS=" + s_.state;
  if (!s_.detail.empty()) line += ": " + s_.detail;
  if (s_.state == "processing" && s_.progress > 0) line += " (" + std::to_string(int(s_.progress * 100)) + "%)";
  sd_notify(0, line.c_str());
}

}  // namespace facebooth::daemon
