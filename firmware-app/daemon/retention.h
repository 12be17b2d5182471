// faceboothd: what the booth keeps of its visitors, for how long, and how it
// is deleted ([privacy], config.h; docs/daemon.md "Privacy").
//
// A job's files are the daemon's own, named by its id (job.h):
// <state>/takes/<id>.mp4 (the raw take), <state>/takes/<id>.track.json,
// <output>/<id>.mp4 (the result) and the record <state>/jobs/<id>.json.
//
// Contract:
// - Deletion is crash-safe in this order: the record is rewritten
//   (atomically, fsynced) with the pointers to the files cleared and
//   `deleted` set, then the files are unlinked and their folders fsynced. A
//   record therefore never points to a file that is gone; a crash in between
//   leaves files no record points to, which the next purge removes. Jobs not
//   finished (recording, recorded, processing) are never touched: their files
//   are what a restart resumes from.
// - request_deletion(state, id): the visitor's "delete my video" — a marker
//   <state>/jobs/<id>.delete, written atomically (fsynced) at once from any
//   thread, so the wish survives a crash; purge() carries it out.
// - forget_take(cfg, job) / forget_result(cfg, job): delete a finished job's
//   take and track / its result now (the record rewritten first; `job` is
//   updated to the saved record).
// - purge(cfg): on the daemon's thread, between takes, at start (after
//   unfinished jobs are resumed) and every purge_every_min:
//     1. every requested deletion: the take, track and result, why "visitor";
//        the marker removed last;
//     2. per finished record: the take and track once older than
//        keep_takes_h, the result once older than keep_results_h (age: the
//        file's modification time), why "retention"; a record whose files
//        are all gone is removed keep_results_h after its last change;
//     3. files named like a job's ("take-*.mp4", "take-*.track.json") that no
//        finished record points to: at once when their record says they were
//        deleted, else (no record at all) by the same ages as above.
//   A record that cannot be read is left alone (resume says why).
//   Returns what it removed.
// Errors: an unlink or a record write that fails is reported in
// PurgeReport::problems (one line each, naming the file) and tried again at
// the next purge; purge itself does not throw.
#pragma once

#include <string>
#include <vector>

#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/job.h"

namespace facebooth::daemon {

struct PurgeReport {
  int takes = 0, tracks = 0, results = 0, records = 0;  // files removed
  std::vector<std::string> visitor_deleted;             // ids whose requested deletion is done
  std::vector<std::string> results_removed;              // result paths removed (any reason)
  std::vector<std::string> problems;
  int files() const { return takes + tracks + results + records; }
};

std::string deletion_marker(const std::string& state_dir, const std::string& id);
void request_deletion(const std::string& state_dir, const std::string& id);  // any thread; throws Error
bool deletion_requested(const std::string& state_dir, const std::string& id);

void forget_take(const Config& cfg, Job& job, const std::string& why);
void forget_result(const Config& cfg, Job& job, const std::string& why);

PurgeReport purge(const Config& cfg);

// One faceboothd (daemon or --purge) a state folder: an exclusive flock(2)
// on <state>/.faceboothd.lock, held for the object's life (the kernel lets go
// when the process dies, however). Throws Error("<state>: in use by another
// faceboothd (pid N)") when it is held.
class StateLock {
 public:
  explicit StateLock(const std::string& state_dir);
  ~StateLock();
  StateLock(const StateLock&) = delete;
  StateLock& operator=(const StateLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace facebooth::daemon
