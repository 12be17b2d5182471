// faceboothd retention: requested deletions, ages, orphans — record first, files after (retention.h).
#include "firmware-app/daemon/retention.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <map>
#include <set>

#include "firmware-app/daemon/names.h"
#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"

namespace facebooth::daemon {

namespace fs = std::filesystem;

namespace {

struct OwnPaths {
  std::string take, track, output;
};

OwnPaths own_paths_of(const Config& c, const std::string& id) {
  const fs::path takes = fs::path(c.state_dir) / "takes";
  return {(takes / (id + ".mp4")).string(), (takes / (id + ".track.json")).string(),
          (fs::path(c.output_dir) / (id + ".mp4")).string()};
}

bool finished(Job::State s) { return s == Job::State::Done || s == Job::State::Failed; }

// Hours since the file was last modified; a negative age (the clock was set
// back) counts as 0. false: no such file.
bool age_h(const std::string& path, double& hours) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return false;
  hours = std::max(0.0, std::difftime(std::time(nullptr), st.st_mtime) / 3600.0);
  return true;
}

bool exists(const std::string& path) {
  struct stat st {};
  return ::lstat(path.c_str(), &st) == 0;
}

// true: removed; false: there was none. Throws Error naming the file otherwise.
bool remove_file(const std::string& path) {
  if (::unlink(path.c_str()) == 0) return true;
  if (errno == ENOENT) return false;
  throw Error(path, std::string("cannot delete (") + std::strerror(errno) + ")");
}

void fsync_dir(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

// The record, with the pointers of the files about to go cleared, saved
// before any of them is unlinked (retention.h).
void clear_pointers(const Config& c, Job& job, bool take, bool track, bool result, const std::string& why) {
  Job j = job;
  if (take) j.take.clear();
  if (track) j.track.clear();
  if (result) j.output.clear();
  j.deleted = now_iso8601();
  j.deleted_why = why;
  save_job(c.state_dir, j);
  job = std::move(j);
}

struct Removed {
  bool take = false, track = false, result = false;
};

Removed remove_files(const Config& c, const std::string& id, bool take, bool track, bool result) {
  const OwnPaths p = own_paths_of(c, id);
  Removed r;
  if (take) r.take = remove_file(p.take);
  if (track) r.track = remove_file(p.track);
  if (result) r.result = remove_file(p.output);
  if (take || track) fsync_dir((fs::path(c.state_dir) / "takes").string());
  if (result) fsync_dir(c.output_dir);
  return r;
}

void count(PurgeReport& r, const Removed& removed, const std::string& output) {
  r.takes += removed.take;
  r.tracks += removed.track;
  if (removed.result) {
    ++r.results;
    r.results_removed.push_back(output);
  }
}

constexpr const char* kMarker = ".delete";

}  // namespace

std::string deletion_marker(const std::string& state_dir, const std::string& id) {
  check_safe_name(id, "job id", (fs::path(state_dir) / "jobs").string());
  return (fs::path(state_dir) / "jobs" / (id + kMarker)).string();
}

void request_deletion(const std::string& state_dir, const std::string& id) {
  fs::create_directories(fs::path(state_dir) / "jobs");
  write_file_atomically(deletion_marker(state_dir, id), "visitor\n");
}

bool deletion_requested(const std::string& state_dir, const std::string& id) {
  return exists(deletion_marker(state_dir, id));
}

void forget_take(const Config& c, Job& job, const std::string& why) {
  const OwnPaths p = own_paths_of(c, job.id);
  const bool take = exists(p.take), track = exists(p.track);
  if (!take && !track && job.take.empty() && job.track.empty()) return;
  clear_pointers(c, job, true, true, false, why);
  remove_files(c, job.id, true, true, false);
}

void forget_result(const Config& c, Job& job, const std::string& why) {
  const OwnPaths p = own_paths_of(c, job.id);
  if (!exists(p.output) && job.output.empty()) return;
  clear_pointers(c, job, false, false, true, why);
  remove_files(c, job.id, false, false, true);
}

PurgeReport purge(const Config& c) {
  PurgeReport r;
  const fs::path jobs_dir = fs::path(c.state_dir) / "jobs";
  const fs::path takes_dir = fs::path(c.state_dir) / "takes";
  const auto attempt = [&](const auto& step) {
    try {
      step();
      return true;
    } catch (const std::exception& e) {
      r.problems.emplace_back(e.what());
      return false;
    }
  };

  // The records, read once: finished ones by id; ids not to touch.
  std::map<std::string, Job> done;
  std::set<std::string> hands_off;  // unfinished, or a record that cannot be read
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(jobs_dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.empty() || name[0] == '.' || e.path().extension() != ".json") continue;
    const std::string id = e.path().stem().string();
    try {
      Job j = load_job(e.path().string());
      if (finished(j.state)) {
        done.emplace(id, std::move(j));
      } else {
        hands_off.insert(id);
      }
    } catch (const std::exception& ex) {
      hands_off.insert(id);
      r.problems.emplace_back(ex.what());
    }
  }

  // 1. The visitors' requests.
  for (const auto& e : fs::directory_iterator(jobs_dir, ec)) {
    const std::string name = e.path().filename().string();
    if (!name.ends_with(kMarker) || name[0] == '.') continue;
    const std::string id = name.substr(0, name.size() - std::strlen(kMarker));
    if (!is_safe_name(id)) {
      attempt([&] { remove_file(e.path().string()); });
      continue;
    }
    if (hands_off.count(id)) continue;  // resumed first; deleted at the next purge
    const OwnPaths p = own_paths_of(c, id);
    const bool ok = attempt([&] {
      auto it = done.find(id);
      if (it != done.end()) clear_pointers(c, it->second, true, true, true, "visitor");
      count(r, remove_files(c, id, true, true, true), p.output);
      remove_file(e.path().string());
      fsync_dir(jobs_dir.string());
    });
    if (ok) r.visitor_deleted.push_back(id);
  }

  // 2. Ages, per finished record.
  const Privacy& keep = c.privacy;
  for (auto& [id, job] : done) {
    const OwnPaths p = own_paths_of(c, id);
    double take_h = 0, track_h = 0, result_h = 0;
    const bool take = age_h(p.take, take_h) && take_h >= keep.keep_takes_h;
    const bool track = age_h(p.track, track_h) && track_h >= keep.keep_takes_h;
    const bool result = age_h(p.output, result_h) && result_h >= keep.keep_results_h;
    if (take || track || result) {
      attempt([&] {
        clear_pointers(c, job, take, track, result, "retention");
        count(r, remove_files(c, id, take, track, result), p.output);
      });
    }
    double record_h = 0;
    const std::string record = job_path(c.state_dir, id);
    if (!exists(p.take) && !exists(p.track) && !exists(p.output) && age_h(record, record_h) &&
        record_h >= keep.keep_results_h) {
      attempt([&] {
        if (remove_file(record)) ++r.records;
        fsync_dir(jobs_dir.string());
      });
    }
  }

  // 3. Files no finished record points to.
  for (const auto& [dir, is_output] : {std::pair{takes_dir, false}, std::pair{fs::path(c.output_dir), true}}) {
    bool removed_any = false;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      const std::string name = e.path().filename().string();
      if (name.rfind("take-", 0) != 0) continue;
      const bool track = !is_output && name.ends_with(".track.json");
      const bool video = !track && name.ends_with(".mp4");
      if (!track && !video) continue;
      const std::string id = name.substr(0, name.size() - (track ? 11 : 4));
      if (!is_safe_name(id) || hands_off.count(id)) continue;
      const auto it = done.find(id);
      bool go = false;
      if (it != done.end()) {
        const Job& j = it->second;
        go = is_output ? j.output.empty() : track ? j.track.empty() : j.take.empty();
      } else if (!exists(job_path(c.state_dir, id))) {
        double h = 0;
        go = age_h(e.path().string(), h) && h >= (is_output ? keep.keep_results_h : keep.keep_takes_h);
      }
      if (!go) continue;
      attempt([&] {
        if (!remove_file(e.path().string())) return;
        removed_any = true;
        if (is_output) {
          ++r.results;
          r.results_removed.push_back(e.path().string());
        } else if (track) {
          ++r.tracks;
        } else {
          ++r.takes;
        }
      });
    }
    if (removed_any) fsync_dir(dir.string());
  }
  return r;
}

StateLock::StateLock(const std::string& state_dir) {
  fs::create_directories(state_dir);
  const std::string path = (fs::path(state_dir) / ".faceboothd.lock").string();
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0640);
  if (fd_ < 0) throw Error(path, std::string("cannot open the lock file (") + std::strerror(errno) + ")");
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    char pid[32] = "";
    const ssize_t n = ::pread(fd_, pid, sizeof pid - 1, 0);
    ::close(fd_);
    fd_ = -1;
    const std::string who = n > 0 ? std::string(pid, static_cast<size_t>(n)) : std::string();
    throw Error(state_dir, "in use by another faceboothd" + (who.empty() ? std::string() : " (pid " + who + ")"));
  }
  const std::string me = std::to_string(::getpid());
  if (::ftruncate(fd_, 0) == 0) {
    [[maybe_unused]] const ssize_t n = ::pwrite(fd_, me.data(), me.size(), 0);
  }
}

StateLock::~StateLock() {
  if (fd_ >= 0) ::close(fd_);
}

}  // namespace facebooth::daemon
