// `facebooth batch MANIFEST`: many shots from one manifest, on this machine
// (--jobs N child processes) or as a Slurm array job (--slurm); the logic is
// firmware-app/batch (manifest.h, results.h, runner.h, slurm.h).
#include <cstdio>
#include <memory>
#include <string>

#include "firmware-app/batch/manifest.h"
#include "firmware-app/batch/results.h"
#include "firmware-app/batch/runner.h"
#include "firmware-app/batch/slurm.h"
#include "firmware-app/commands.h"
#include "pipeline/common/error.h"

namespace facebooth::cli {

namespace {

struct BatchArgs {
  std::string manifest, partition, predictor;
  int jobs = 1;
  int task = -1, prepare_target = -1, progress_fd = -1;
  bool slurm = false, submit = false, status = false, prepare = false, force = false, check = false, quiet = false;
};

// Every problem on its own line, then the one-line error main() prints.
batch::Manifest checked_manifest(const std::string& path) {
  try {
    return batch::load_manifest(path);
  } catch (const batch::ManifestError& e) {
    for (const auto& p : e.problems()) std::fprintf(stderr, "facebooth: %s\n", p.c_str());
    throw Error(path, std::to_string(e.problems().size()) + (e.problems().size() == 1 ? " problem" : " problems") +
                          " in the manifest (above); nothing was run");
  }
}

void run_batch(const BatchArgs& a, const CLI::App& cmd) {
  const batch::Manifest m = checked_manifest(a.manifest);  // every problem, before anything runs
  batch::RunOptions ro;
  ro.predictor = a.predictor;
  ro.quiet = a.quiet;
  ro.force = a.force;
  ro.progress_fd = a.progress_fd;
  if (a.check) {
    std::printf("%s: %zu shots, manifest valid\n", m.path.c_str(), m.shots.size());
    return;
  }
  if (a.status) {
    for (const auto& l : batch::status_lines(m)) std::printf("%s\n", l.c_str());
    return;
  }
  if (a.task >= 0 || a.prepare_target >= 0) {
    const int i = a.task >= 0 ? a.task : a.prepare_target;
    if (static_cast<size_t>(i) >= m.shots.size())
      throw Error(m.path, "no shot with index " + std::to_string(i) + " (it has " + std::to_string(m.shots.size()) +
                              ", from 0)");
    if (a.prepare_target >= 0) {
      batch::prepare_targets(m, {static_cast<size_t>(i)}, ro);
      return;
    }
    if (batch::run_shot(m, static_cast<size_t>(i), ro) != 0) throw Error("shot '" + m.shots[i].id + "'", "failed");
    return;
  }
  if (a.prepare) {
    batch::prepare_targets(m, batch::pending_shots(m, a.force), ro);
    return;
  }
  if (a.slurm) {
    batch::SlurmOptions so;
    so.partition = a.partition;
    so.max_running = cmd.count("--jobs") ? a.jobs : 0;
    so.force = a.force;
    so.predictor = a.predictor;
    const batch::SlurmScripts s = batch::write_slurm_scripts(m, so);
    if (s.shots.empty()) {
      std::fprintf(stderr, "facebooth batch: every shot of %s is current: nothing to submit\n", m.path.c_str());
      return;
    }
    std::fprintf(stderr, "facebooth batch: %zu shot%s as array %s: %s\n", s.tasks, s.tasks == 1 ? "" : "s",
                 s.array.c_str(), s.shots.c_str());
    if (!s.prepare.empty()) std::fprintf(stderr, "facebooth batch: prepare step: %s\n", s.prepare.c_str());
    if (!a.submit) {
      if (s.prepare.empty())
        std::fprintf(stderr, "submit with: sbatch %s\n", s.shots.c_str());
      else
        std::fprintf(stderr, "submit with: sbatch --dependency=afterok:$(sbatch --parsable %s) %s\n",
                     s.prepare.c_str(), s.shots.c_str());
      return;
    }
    const batch::Submitted sub = batch::submit(m, s);
    if (!sub.prepare_job.empty())
      std::fprintf(stderr, "facebooth batch: prepare job %s, shots array job %s (after it)\n", sub.prepare_job.c_str(),
                   sub.array_job.c_str());
    std::printf("%s\n", sub.array_job.c_str());
    return;
  }
  batch::LocalOptions lo;
  lo.jobs = a.jobs;
  lo.run = ro;
  const int failed = batch::run_local(m, lo);
  if (failed > 0)
    throw Error(m.path, std::to_string(failed) + " shot" + (failed == 1 ? "" : "s") + " failed (see `facebooth batch " +
                            a.manifest + " --status`)");
}

}  // namespace

void add_batch_command(CLI::App& app) {
  auto a = std::make_shared<BatchArgs>();
  CLI::App* cmd = app.add_subcommand(
      "batch", "Many shots from a manifest (TOML or JSON): locally with --jobs N, or as a Slurm array job");
  cmd->add_option("MANIFEST", a->manifest, "the shot manifest (.toml or .json; README \"Many shots\")")->required();
  cmd->add_option("-j,--jobs", a->jobs, "local: shots at once (1); --slurm: at most this many tasks at once (%N)")
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--slurm", a->slurm, "write an sbatch array script (one task per shot) instead of running");
  cmd->add_option("--partition", a->partition, "--slurm: the Slurm partition");
  cmd->add_flag("--submit", a->submit, "--slurm: submit it with sbatch and print the array job id");
  cmd->add_flag("--status", a->status, "print every shot's state from the results file (and sacct's)");
  cmd->add_flag("--check", a->check, "only validate the manifest");
  cmd->add_flag("--force", a->force, "run shots even when they are current");
  cmd->add_option("--task", a->task, "run only the shot with this index (from 0): what a worker / array task runs")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--prepare", a->prepare, "only prepare the targets the pending shots need (the Slurm prepare job)");
  cmd->add_option("--prepare-target", a->prepare_target, "only prepare the target of the shot with this index")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--progress-fd", a->progress_fd, "write the shot's progress fraction lines to this descriptor")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--landmarks", a->predictor, "dlib 68-point shape predictor");
  cmd->add_flag("-q,--quiet", a->quiet, "no progress output");
  cmd->callback([a, cmd] {
    const int modes = (a->slurm ? 1 : 0) + (a->status ? 1 : 0) + (a->check ? 1 : 0) + (a->task >= 0 ? 1 : 0) +
                      (a->prepare ? 1 : 0) + (a->prepare_target >= 0 ? 1 : 0);
    if (modes > 1)
      throw Error("batch", "--slurm, --status, --check, --task, --prepare and --prepare-target exclude each other");
    if ((a->submit || !a->partition.empty()) && !a->slurm) throw Error("batch", "--submit and --partition go with --slurm");
    run_batch(*a, *cmd);
  });
}

}  // namespace facebooth::cli
