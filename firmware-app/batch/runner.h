// facebooth batch: running shots — one in this process, or many in child processes.
//
// Contract:
// - run_shot(): one shot, in this process: the unit of work of a local worker
//   and of a Slurm array task (`facebooth batch M --task I`). Skips a shot that
//   is current (results.h) unless `force`; else records it "running" (host,
//   pid, Slurm job and task from SLURM_ARRAY_JOB_ID / SLURM_ARRAY_TASK_ID),
//   prepares its target if that was not done yet (normally the batch's prepare
//   step did), tracks the source, replay()s into the prepared target (the
//   output written to a temporary name and renamed: replay.h), measures the
//   result (pipeline/quality: the daemon's figures, identity every
//   quality_stride frames when the face descriptor is installed) and records
//   it "done" with the input and output hashes; any Error records "failed"
//   with its one line. Returns 0 (done or skipped) or 1 (failed).
//   progress_fd ≥ 0: the shot's overall fraction (0..1, "%.4f\n" lines) is
//   written there as it runs (the parent's progress bar); SIGPIPE is ignored.
// - prepare_targets(): tracks every distinct target clip of `shots` that has
//   no prepared folder yet (prepared_dir(), results.h) — each once, even when
//   many shots share it; folders already there are kept.
// - run_local(): the whole batch on this machine: every shot that is not
//   current (all with `force`) runs in a child process (fork + exec of this
//   very facebooth: `batch M --task I --progress-fd N`), at most `jobs` at a
//   time, after the targets they need were prepared — also in children, at
//   most `jobs` at a time, one per distinct target. Child processes, not
//   threads: a crash (a signal) or a runaway allocation in one shot ends that
//   shot only, its memory goes back to the system when it exits, and the
//   face-descriptor net (not thread-safe) and dlib's detector need no sharing.
//   A child's stdout and stderr go to <work>/logs/<id>.log (prepare:
//   prepare-<folder>.log). One Progress line ("batch M", shots × 1000 units)
//   sums the children's fractions. A child that dies without recording its
//   end (a signal, an exit without a record) is recorded "failed" with how it
//   ended. Returns the number of failed shots; prints one line per shot.
// Errors: Error for a manifest or results file that cannot be read; a shot's
//   own failure is its record, not an exception.
#pragma once

#include <string>
#include <vector>

#include "firmware-app/batch/manifest.h"

namespace facebooth::batch {

struct RunOptions {
  std::string predictor;  // dlib shape predictor; empty: the default
  bool quiet = false;
  bool force = false;     // run even current shots
  int progress_fd = -1;
};

int run_shot(const Manifest& m, size_t index, const RunOptions& o);
void prepare_targets(const Manifest& m, const std::vector<size_t>& shots, const RunOptions& o);

struct LocalOptions {
  int jobs = 1;
  RunOptions run;
  std::string executable;  // empty: /proc/self/exe
};
int run_local(const Manifest& m, const LocalOptions& o);

// The shots that are not current (all with force), by index; `why` (if given)
// gets each one's reason ("never run", "source changed", ...).
std::vector<size_t> pending_shots(const Manifest& m, bool force, std::vector<std::string>* why = nullptr);
// The distinct prepared folders `shots` need that do not exist yet, each with
// the first shot that needs it.
std::vector<std::pair<std::string, size_t>> unprepared_targets(const Manifest& m, const std::vector<size_t>& shots);

std::string self_executable();

}  // namespace facebooth::batch
