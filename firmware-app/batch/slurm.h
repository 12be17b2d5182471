// facebooth batch: the manifest as a Slurm array job (sbatch), and its status.
//
// Contract:
// - array_spec(): Slurm's --array value for shot indices, runs of consecutive
//   indices as ranges, "%M" appended when max_running > 0: {0,1,2,5} and 2 →
//   "0-2,5%2". Task → shot: SLURM_ARRAY_TASK_ID is the shot's index in the
//   manifest (0-based, Shot::index).
// - write_slurm_scripts(): under <work>/slurm/, written atomically and made
//   executable: shots.sbatch — one array task per shot not current (all with
//   force), each `exec <facebooth> batch <manifest> --task $SLURM_ARRAY_TASK_ID`
//   with the absolute paths of this facebooth and the manifest, logs in
//   <work>/logs/slurm-%A_%a.out; and, when some target is not prepared yet,
//   prepare.sbatch — one job running `batch <manifest> --prepare`, which the
//   array waits for (submit(): --dependency=afterok:<prepare job>). Options:
//   --partition, --job-name facebooth-<manifest stem>; the environment is
//   exported (sbatch's default), so FACEBOOTH_DATA_DIR and the like reach the
//   tasks. Nothing pending: no scripts, shots is empty.
// - submit(): runs `sbatch --parsable` (found on PATH) for prepare.sbatch, then
//   for shots.sbatch with the dependency, and records both job ids in the
//   results file ("slurm": {"prepare_job", "array_job", "array", "submitted"}).
//   Error("sbatch: <its stderr, one line>") when sbatch fails or is missing.
// - status_lines(): one line per shot from the results file and the manifest
//   (status, seconds, frames, seam visibility, identity; "pending" for no
//   record, "stale (<why>)" for a done shot whose inputs changed), a summary,
//   then, when a job was submitted and `sacct` is on PATH, its per-task states
//   (sacct's own error line when accounting is off, then squeue's view).
// - run_capture(): fork + exec of argv (PATH search), stdout captured, stderr
//   captured; no shell, so no quoting problem with paths.
#pragma once

#include <string>
#include <vector>

#include "firmware-app/batch/manifest.h"

namespace facebooth::batch {

std::string array_spec(const std::vector<size_t>& indices, int max_running);

struct SlurmOptions {
  std::string partition;
  int max_running = 0;  // %M; 0: no limit
  bool force = false;
  std::string executable;  // empty: this facebooth
  std::string predictor;   // passed on as --landmarks when given
};

struct SlurmScripts {
  std::string prepare;  // empty: no target to prepare
  std::string shots;    // empty: nothing pending
  std::string array;    // the --array value
  size_t tasks = 0;
};
SlurmScripts write_slurm_scripts(const Manifest& m, const SlurmOptions& o);

struct Submitted {
  std::string prepare_job;  // empty: no prepare job
  std::string array_job;
};
Submitted submit(const Manifest& m, const SlurmScripts& s);

std::vector<std::string> status_lines(const Manifest& m);

struct Captured {
  int status = -1;  // exit status; -1: not run (not found) or killed
  std::string out, err;
};
Captured run_capture(const std::vector<std::string>& argv);
bool on_path(const std::string& program);

}  // namespace facebooth::batch
