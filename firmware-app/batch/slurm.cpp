// The manifest as a Slurm array job, and the batch's status (slurm.h).
#include "firmware-app/batch/slurm.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "firmware-app/batch/results.h"
#include "firmware-app/batch/runner.h"
#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"

namespace facebooth::batch {

namespace fs = std::filesystem;
using nlohmann::json;

std::string array_spec(const std::vector<size_t>& idx, int max_running) {
  std::string s;
  for (size_t i = 0; i < idx.size();) {
    size_t j = i;
    while (j + 1 < idx.size() && idx[j + 1] == idx[j] + 1) ++j;
    if (!s.empty()) s += ",";
    s += std::to_string(idx[i]);
    if (j > i) s += "-" + std::to_string(idx[j]);
    i = j + 1;
  }
  if (max_running > 0) s += "%" + std::to_string(max_running);
  return s;
}

namespace {

// Single-quoted for sh: every byte literal, ' as '\''.
std::string sh_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// #SBATCH values are not parsed by a shell: a newline would end the line, so refuse one.
std::string sbatch_value(const std::string& v, const std::string& what) {
  if (v.find_first_of("\n\r") != std::string::npos) throw Error(what, "must be one line");
  return v;
}

void write_script(const std::string& path, const std::string& text) {
  write_file_atomically(path, text);
  ::chmod(path.c_str(), 0755);
}

std::string header(const Manifest& m, const SlurmOptions& o, const std::string& name, const std::string& log) {
  std::string h = "#!/bin/sh\n";
  h += "# Written by `facebooth batch " + sbatch_value(m.path, "manifest path") + " --slurm`: do not edit, rewrite.\n";
  h += "#SBATCH --job-name=" + sbatch_value(name, "job name") + "\n";
  h += "#SBATCH --output=" + sbatch_value(log, "log path") + "\n";
  if (!o.partition.empty()) h += "#SBATCH --partition=" + sbatch_value(o.partition, "--partition") + "\n";
  return h;
}

}  // namespace

SlurmScripts write_slurm_scripts(const Manifest& m, const SlurmOptions& o) {
  SlurmScripts out;
  const std::vector<size_t> todo = pending_shots(m, o.force);
  if (todo.empty()) return out;
  const std::string exe = o.executable.empty() ? self_executable() : o.executable;
  const fs::path dir = fs::path(m.work_dir) / "slurm";
  std::error_code ec;
  fs::create_directories(dir, ec);
  fs::create_directories(m.logs_dir(), ec);
  if (ec) throw Error(dir.string(), "cannot create the folder (" + ec.message() + ")");
  const std::string name = "facebooth-" + fs::path(m.path).stem().string();
  std::string common = sh_quote(exe) + " batch " + sh_quote(m.path);
  if (!o.predictor.empty()) common += " --landmarks " + sh_quote(o.predictor);
  if (!unprepared_targets(m, todo).empty()) {
    out.prepare = (dir / "prepare.sbatch").string();
    std::string s = header(m, o, name + "-prepare", (fs::path(m.logs_dir()) / "slurm-prepare-%j.out").string());
    s += "# Tracks each distinct target clip once; the shots' array job waits for it (afterok).\n";
    s += "exec " + common + " --prepare\n";
    write_script(out.prepare, s);
  }
  out.array = array_spec(todo, o.max_running);
  out.tasks = todo.size();
  out.shots = (dir / "shots.sbatch").string();
  std::string s = header(m, o, name, (fs::path(m.logs_dir()) / "slurm-%A_%a.out").string());
  s += "#SBATCH --array=" + out.array + "\n";
  s += "# One task per shot: SLURM_ARRAY_TASK_ID is the shot's index in the manifest (from 0).\n";
  s += "exec " + common + " --task \"$SLURM_ARRAY_TASK_ID\"" + (o.force ? " --force" : "") + "\n";
  write_script(out.shots, s);
  return out;
}

bool on_path(const std::string& program) {
  const char* path = std::getenv("PATH");
  if (!path) return false;
  std::stringstream ss(path);
  std::string d;
  while (std::getline(ss, d, ':'))
    if (!d.empty() && ::access((fs::path(d) / program).c_str(), X_OK) == 0) return true;
  return false;
}

Captured run_capture(const std::vector<std::string>& args) {
  Captured c;
  if (args.empty() || !on_path(args[0])) {
    c.err = (args.empty() ? std::string("?") : args[0]) + ": not found on PATH";
    return c;
  }
  int out[2], err[2];
  if (::pipe2(out, O_CLOEXEC) != 0) throw Error(args[0], std::string("cannot make a pipe (") + std::strerror(errno) + ")");
  if (::pipe2(err, O_CLOEXEC) != 0) {
    ::close(out[0]);
    ::close(out[1]);
    throw Error(args[0], std::string("cannot make a pipe (") + std::strerror(errno) + ")");
  }
  std::vector<std::string> copy = args;
  std::vector<char*> argv;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw Error(args[0], std::string("cannot fork (") + std::strerror(errno) + ")");
  if (pid == 0) {
    ::dup2(out[1], 1);
    ::dup2(err[1], 2);
    const int devnull = ::open("/dev/null", O_RDONLY);
    if (devnull >= 0) ::dup2(devnull, 0);
    ::execvp(argv[0], argv.data());
    _exit(127);
  }
  ::close(out[1]);
  ::close(err[1]);
  pollfd fds[2] = {{out[0], POLLIN, 0}, {err[0], POLLIN, 0}};
  int open_fds = 2;
  char buf[4096];
  while (open_fds > 0) {
    if (::poll(fds, 2, -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (int k = 0; k < 2; ++k) {
      if (fds[k].fd < 0 || !(fds[k].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      const ssize_t n = ::read(fds[k].fd, buf, sizeof buf);
      if (n > 0) {
        (k == 0 ? c.out : c.err).append(buf, static_cast<size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        ::close(fds[k].fd);
        fds[k].fd = -1;
        --open_fds;
      }
    }
  }
  for (auto& f : fds)
    if (f.fd >= 0) ::close(f.fd);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  c.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return c;
}

namespace {

std::string first_line(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  const size_t nl = s.find('\n');
  return nl == std::string::npos ? s : s.substr(0, nl);
}

// `sbatch --parsable` prints "<job id>[;<cluster>]".
std::string sbatch(const std::vector<std::string>& args) {
  std::vector<std::string> argv{"sbatch", "--parsable"};
  argv.insert(argv.end(), args.begin(), args.end());
  const Captured c = run_capture(argv);
  const std::string id = first_line(c.out).substr(0, first_line(c.out).find(';'));
  if (c.status != 0 || id.empty() || id.find_first_not_of("0123456789") != std::string::npos)
    throw Error("sbatch", first_line(c.err.empty() ? c.out : c.err) + (c.status > 0 ? " (exit status " +
                                                                           std::to_string(c.status) + ")" : ""));
  return id;
}

}  // namespace

Submitted submit(const Manifest& m, const SlurmScripts& s) {
  Submitted r;
  if (s.shots.empty()) return r;
  if (!s.prepare.empty()) r.prepare_job = sbatch({s.prepare});
  std::vector<std::string> args;
  if (!r.prepare_job.empty()) args.push_back("--dependency=afterok:" + r.prepare_job);
  args.push_back(s.shots);
  r.array_job = sbatch(args);
  update_results(m, [&](json& res) {
    res["slurm"] = {{"prepare_job", r.prepare_job}, {"array_job", r.array_job}, {"array", s.array},
                    {"submitted", now_iso8601()}};
  });
  return r;
}

std::vector<std::string> status_lines(const Manifest& m) {
  const json res = read_results(m);
  std::vector<std::string> lines;
  size_t done = 0, failed = 0, running = 0, pending = 0, stale = 0;
  auto fmt = [](const json& v, int decimals) {
    if (!v.is_number()) return std::string("-");
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v.get<double>());
    return std::string(buf);
  };
  for (const Shot& s : m.shots) {
    const json r = record_of(res, s.id);
    std::string st = r.is_null() ? "pending" : r.value("status", "?");
    std::string line = s.id + ": ";
    if (st == "done") {
      std::string why;
      try {
        why = why_not_current(r, s);
      } catch (const Error& e) {
        why = e.what();
      }
      if (!why.empty()) {
        st = "stale (" + why + ")";
        ++stale;
      } else {
        ++done;
      }
      const json q = r.value("quality", json::object());
      line += st + ", " + fmt(r.contains("seconds") ? r["seconds"].value("total", json()) : json(), 1) + " s, " +
              fmt(r.value("frames", json()), 0) + " frames, seam visibility " +
              fmt(q.contains("seam_visibility") && q["seam_visibility"].is_object() ? q["seam_visibility"].value("mean", json())
                                                                                   : json(),
                  2) +
              ", nearer the source " +
              fmt(q.contains("identity") && q["identity"].is_object()
                      ? q["identity"].value("nearer_source_fraction", json())
                      : json(),
                  2) +
              " -> " + s.output;
    } else if (st == "failed") {
      ++failed;
      line += "failed: " + r.value("error", "?");
    } else if (st == "running") {
      ++running;
      line += "running on " + r.value("host", "?") + " since " + r.value("started", "?");
      if (r.contains("slurm")) line += " (Slurm " + r["slurm"].value("job", "?") + "_" + r["slurm"].value("task", "?") + ")";
    } else {
      ++pending;
      line += st;
    }
    lines.push_back(line);
  }
  lines.push_back(std::to_string(m.shots.size()) + " shots: " + std::to_string(done) + " done, " +
                  std::to_string(stale) + " stale, " + std::to_string(failed) + " failed, " +
                  std::to_string(running) + " running, " + std::to_string(pending) + " pending (" +
                  m.results_path() + ")");
  if (res.contains("slurm") && res["slurm"].is_object()) {
    const json& sl = res["slurm"];
    const std::string job = sl.value("array_job", "");
    lines.push_back("Slurm: array job " + job + " (--array=" + sl.value("array", "") + ")" +
                    (sl.value("prepare_job", "").empty() ? "" : ", prepare job " + sl.value("prepare_job", "")) +
                    ", submitted " + sl.value("submitted", "?"));
    std::string jobs = job;
    if (!sl.value("prepare_job", "").empty()) jobs = sl.value("prepare_job", "") + "," + job;
    if (on_path("sacct")) {
      const Captured c = run_capture({"sacct", "-j", jobs, "-n", "-P", "-X", "-o", "JobID,JobName,State,Elapsed,ExitCode"});
      if (c.status == 0) {
        std::stringstream ss(c.out);
        std::string l;
        while (std::getline(ss, l))
          if (!l.empty()) lines.push_back("  sacct: " + l);
      } else {
        lines.push_back("  sacct: " + first_line(c.err.empty() ? c.out : c.err));
      }
    } else {
      lines.push_back("  sacct: not on PATH");
    }
    if (on_path("squeue")) {
      const Captured c = run_capture({"squeue", "-h", "-j", jobs, "-o", "%i %T %M %R"});
      if (c.status == 0) {
        std::stringstream ss(c.out);
        std::string l;
        size_t n = 0;
        while (std::getline(ss, l))
          if (!l.empty()) lines.push_back("  squeue: " + l), ++n;
        if (n == 0) lines.push_back("  squeue: none of its tasks is queued or running");
      }
    }
  }
  return lines;
}

}  // namespace facebooth::batch
