// Running shots: one in this process (a worker, a Slurm task) or the whole
// batch in child processes (runner.h).
#include "firmware-app/batch/runner.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <optional>
#include <set>

#include <nlohmann/json.hpp>

#include "firmware-app/batch/results.h"
#include "pipeline/blend/blend.h"
#include "pipeline/colour/colour.h"
#include "pipeline/common/error.h"
#include "pipeline/common/progress.h"
#include "pipeline/common/same_file.h"
#include "pipeline/identity/identity.h"
#include "pipeline/media/media.h"
#include "pipeline/quality/quality.h"
#include "pipeline/replay/replay.h"
#include "pipeline/track/track.h"

namespace facebooth::batch {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// The shot's overall fraction to the parent, never backwards.
class FractionPipe {
 public:
  explicit FractionPipe(int fd) : fd_(fd) {
    if (fd_ >= 0) ::signal(SIGPIPE, SIG_IGN);  // a parent gone: the shot still finishes and records itself
  }
  void operator()(double f) {
    if (fd_ < 0 || f < last_ + 0.002) return;
    last_ = std::min(1.0, f);
    char buf[32];
    const int n = std::snprintf(buf, sizeof buf, "%.4f\n", last_);
    if (::write(fd_, buf, static_cast<size_t>(n)) < 0) fd_ = -1;
  }

 private:
  int fd_;
  double last_ = -1;
};

json options_json(const ShotOptions& o) {
  return {{"mask", o.mask},         {"retime", o.retime},         {"audio", o.audio},
          {"method", o.method},     {"colour", o.colour},         {"membrane", o.membrane},
          {"core_rings", o.core_rings}, {"crf", o.crf},           {"model", model_path(o)},
          {"quality_stride", o.quality_stride}, {"quality", o.quality}};
}

std::string env_or_empty(const char* name) {
  const char* v = std::getenv(name);
  return v ? v : "";
}

const std::string& predictor_or_default(const RunOptions& o) {
  static const std::string def = LandmarkDetector::kDefaultPredictor;
  return o.predictor.empty() ? def : o.predictor;
}

// The result's figures, as the daemon makes them for a take (daemon.cpp take_quality).
json shot_quality(const Shot& s, const TrackedClip& source, const TrackedClip& target, const RetimeMap& retime,
                  const FaceModel& model, const std::function<void(double)>& progress) {
  try {
    const auto t0 = Clock::now();
    std::optional<FaceDescriptorNet> net;
    std::string no_net = "quality_stride 0";
    if (s.options.quality_stride > 0) {
      try {
        net.emplace();
      } catch (const Error& e) {
        no_net = e.what();
      }
    }
    QualityOptions qo;
    qo.identity_stride = s.options.quality_stride;
    qo.reference_frames = 5;
    qo.on_progress = progress;
    const QualityClip sc{source.video, &source.track, &source.frames, std::nullopt};
    const QualityClip tc{target.video, &target.track, &target.frames, std::nullopt};
    const bool by_map = retime.direction == RetimeDirection::TargetToSource;
    QualityReport r = evaluate_result(s.output, tc, &sc, model, net ? &*net : nullptr, qo, by_map ? &retime.map : nullptr);
    if (!net) r.identity_note = "identity unavailable: " + no_net;
    json j = to_json(r);
    j["identity_stride"] = s.options.quality_stride;
    j["seconds"] = seconds_since(t0);
    return j;
  } catch (const std::exception& e) {
    return {{"error", e.what()}};
  }
}

}  // namespace

std::string self_executable() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw Error("/proc/self/exe", "cannot find the running facebooth (" + ec.message() + ")");
  return p.string();
}

std::vector<size_t> pending_shots(const Manifest& m, bool force, std::vector<std::string>* why) {
  const json results = read_results(m);
  std::vector<size_t> out;
  if (why) why->assign(m.shots.size(), "");
  for (const Shot& s : m.shots) {
    std::string w = "forced";
    if (!force) {
      try {
        w = why_not_current(record_of(results, s.id), s);
      } catch (const Error& e) {
        w = e.what();
      }
    }
    if (why) (*why)[s.index] = w;
    if (!w.empty()) out.push_back(s.index);
  }
  return out;
}

std::vector<std::pair<std::string, size_t>> unprepared_targets(const Manifest& m, const std::vector<size_t>& shots) {
  std::vector<std::pair<std::string, size_t>> out;
  std::set<std::string> seen;
  for (size_t i : shots) {
    const Shot& s = m.shots.at(i);
    if (!s.target_is_video) continue;
    const std::string dir = prepared_dir(m, s);
    if (is_prepared(dir) || !seen.insert(dir).second) continue;
    out.emplace_back(dir, i);
  }
  return out;
}

void prepare_targets(const Manifest& m, const std::vector<size_t>& shots, const RunOptions& o) {
  const auto todo = unprepared_targets(m, shots);
  if (todo.empty()) return;
  FractionPipe report(o.progress_fd);
  const LandmarkDetector detector(predictor_or_default(o));
  std::map<std::string, FaceModel> models;
  for (size_t k = 0; k < todo.size(); ++k) {
    const Shot& s = m.shots.at(todo[k].second);
    const std::string mp = model_path(s.options);
    if (!models.count(mp)) models.emplace(mp, FaceModel::load(mp));
    Progress progress("prepare " + s.target, probe(s.target).frame_count, o.quiet,
                      [&](const std::string&, double f) {
                        report((static_cast<double>(k) + f) / static_cast<double>(todo.size()));
                      });
    prepare_target(s.target, todo[k].first, models.at(mp), detector, &progress);
    progress.finish();
  }
  report(1);
}

int run_shot(const Manifest& m, size_t index, const RunOptions& o) {
  const Shot& s = m.shots.at(index);
  FractionPipe report(o.progress_fd);
  if (!o.force) {
    const std::string why = why_not_current(record_of(read_results(m), s.id), s);
    if (why.empty()) {
      if (!o.quiet) std::fprintf(stderr, "facebooth batch: shot '%s' is current: skipped\n", s.id.c_str());
      report(1);
      return 0;
    }
  }
  const auto t0 = Clock::now();
  json rec = {{"id", s.id},       {"index", s.index},     {"status", "running"},
              {"source", s.source}, {"target", s.target}, {"output", s.output},
              {"options", options_json(s.options)},       {"host", host_name()},
              {"pid", static_cast<int64_t>(::getpid())},  {"started", now_iso8601()}};
  const std::string job = env_or_empty("SLURM_ARRAY_JOB_ID"), task = env_or_empty("SLURM_ARRAY_TASK_ID");
  if (!job.empty()) rec["slurm"] = {{"job", job}, {"task", task}};
  update_record(m, rec);
  try {
    rec["inputs"] = shot_inputs(s);  // before the work: an input edited while it runs makes the shot stale
    const FaceModel model = FaceModel::load(model_path(s.options));
    const std::string dir = prepared_dir(m, s);
    std::optional<LandmarkDetector> detector;
    detector.emplace(predictor_or_default(o));
    double seconds_prepare = 0;
    if (!is_prepared(dir)) {  // normally the batch's prepare step did it
      const auto tp = Clock::now();
      Progress progress("prepare " + s.target, probe(s.target).frame_count, o.quiet,
                        [&](const std::string&, double f) { report(0.2 * f); });
      prepare_target(s.target, dir, model, *detector, &progress);
      progress.finish();
      seconds_prepare = seconds_since(tp);
    }
    rec["prepared"] = dir;
    std::vector<std::string> inputs = target_inputs(dir);
    inputs.push_back(s.source);
    if (s.options.painted_mask()) inputs.push_back(s.options.mask);
    refuse_overwrite(s.output, inputs);
    const fs::path out_dir = fs::path(s.output).parent_path();
    std::error_code ec;
    fs::create_directories(out_dir, ec);
    if (ec) throw Error(out_dir.string(), "cannot create the output folder (" + ec.message() + ")");
    const double base = seconds_prepare > 0 ? 0.2 : 0;
    auto part = [&](double lo, double hi, double f) { report(base + (1 - base) * (lo + (hi - lo) * f)); };

    TrackedClip target = load_target(dir, model, *detector, true);
    const auto tt = Clock::now();
    TrackedClip source;
    source.video = s.source;
    {
      Progress progress("track " + s.source, probe(s.source).frame_count, o.quiet,
                        [&](const std::string&, double f) { part(0, 0.45, f); });
      source.track = track_video(s.source, model, *detector, {}, {}, &progress, &source.frames);
      progress.finish();
    }
    if (source.track.tracked_count() == 0) throw Error(s.source, "no face found in any frame");
    const double seconds_track = seconds_since(tt);
    detector.reset();  // ~100 MB of dlib predictor: not needed past tracking

    ReplayOptions ro;
    ro.mask = s.options.mask;
    ro.retime = parse_retime_direction(s.options.retime);
    ro.audio = parse_audio_choice(s.options.audio);
    ro.method = parse_blend_method(s.options.method);
    ro.colour = parse_colour_mode(s.options.colour);
    ro.membrane = parse_membrane_kind(s.options.membrane);
    ro.core_rings = s.options.core_rings;
    ro.crf = s.options.crf;
    ro.quiet = o.quiet;
    ro.on_progress = [&](const std::string& stage, double f) {
      if (stage == "align") part(0.45, 0.6, f);
      else if (stage == "seam") part(0.6, 0.65, f);
      else if (stage == "blend") part(0.65, 0.85, f);
    };
    const ReplayResult rr = replay(source, target, s.output, ro, model);
    rec["output_hash"] = file_hash(s.output);
    rec["frames"] = rr.frames;
    json seconds = rr.stage_seconds;
    seconds["track"] = seconds_track;
    if (seconds_prepare > 0) seconds["prepare"] = seconds_prepare;
    rec["metrics"] = rr.metrics;
    rec["retime_cost"] = rr.retime.cost;
    if (s.options.quality) {
      rec["quality"] = shot_quality(s, source, target, rr.retime, model, [&](double f) { part(0.85, 1, f); });
      if (rec["quality"].contains("seconds")) seconds["quality"] = rec["quality"]["seconds"];
    }
    seconds["total"] = seconds_since(t0);
    rec["seconds"] = seconds;
    rec["status"] = "done";
    rec["finished"] = now_iso8601();
    update_record(m, rec);
    report(1);
    if (!o.quiet)
      std::fprintf(stderr, "facebooth batch: shot '%s' done: %s (%lld frames, %.1f s)\n", s.id.c_str(),
                   s.output.c_str(), static_cast<long long>(rr.frames), seconds_since(t0));
    return 0;
  } catch (const std::exception& e) {
    rec["status"] = "failed";
    rec["error"] = e.what();
    rec["finished"] = now_iso8601();
    rec["seconds"] = {{"total", seconds_since(t0)}};
    try {
      update_record(m, rec);
    } catch (const std::exception& e2) {
      std::fprintf(stderr, "facebooth batch: shot '%s': failure not recorded (%s)\n", s.id.c_str(), e2.what());
    }
    std::fprintf(stderr, "facebooth batch: shot '%s' failed: %s\n", s.id.c_str(), e.what());
    return 1;
  }
}

namespace {

// One child: a prepare or a shot.
struct Task {
  bool prepare = false;
  size_t shot = 0;        // the shot (prepare: the first shot needing the folder)
  int needs = -1;         // shot: the prepare task it waits for
  std::string log;
  enum class State { Waiting, Running, Done, Failed } state = State::Waiting;
  pid_t pid = -1;
  int pipe_fd = -1;
  std::string partial;    // an unfinished line from the pipe
  double fraction = 0;
  Clock::time_point started;
  std::string end;        // how the child ended, for the log line
};

std::string ended(int status) {
  if (WIFEXITED(status)) return "exit status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return std::string("killed by signal ") + std::to_string(WTERMSIG(status)) + " (" +
                                  strsignal(WTERMSIG(status)) + ")";
  return "ended with status " + std::to_string(status);
}

void start(Task& t, const Manifest& m, const LocalOptions& o, const std::string& exe) {
  int p[2];
  if (::pipe2(p, O_CLOEXEC) != 0) throw Error("batch", std::string("cannot make a pipe (") + std::strerror(errno) + ")");
  const int log = ::open(t.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log < 0) {
    ::close(p[0]);
    ::close(p[1]);
    throw Error(t.log, std::string("cannot write the log (") + std::strerror(errno) + ")");
  }
  std::vector<std::string> args{exe, "batch", m.path, t.prepare ? "--prepare-target" : "--task",
                                std::to_string(t.shot), "--progress-fd", "3"};
  if (!o.run.predictor.empty()) args.insert(args.end(), {"--landmarks", o.run.predictor});
  if (o.run.force && !t.prepare) args.push_back("--force");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(p[0]);
    ::close(p[1]);
    ::close(log);
    throw Error("batch", std::string("cannot fork (") + std::strerror(errno) + ")");
  }
  if (pid == 0) {  // child: only async-signal-safe calls until exec
    ::dup2(p[1], 3);  // dup2 clears close-on-exec on fd 3
    if (p[1] == 3) ::fcntl(3, F_SETFD, 0);
    ::dup2(log, 1);
    ::dup2(log, 2);
    const int devnull = ::open("/dev/null", O_RDONLY);
    if (devnull >= 0) ::dup2(devnull, 0);
    ::execv(exe.c_str(), argv.data());
    _exit(127);
  }
  ::close(p[1]);
  ::close(log);
  ::fcntl(p[0], F_SETFL, O_NONBLOCK);  // the parent's end only: a child never blocks on its progress lines
  t.pid = pid;
  t.pipe_fd = p[0];
  t.state = Task::State::Running;
  t.started = Clock::now();
}

// Reads what is there; `last`: the child has exited, so close the pipe once it is drained.
void read_fractions(Task& t, bool last = false) {
  char buf[512];
  const ssize_t n = ::read(t.pipe_fd, buf, sizeof buf);
  if (n <= 0) {
    if (last || n == 0 || (errno != EINTR && errno != EAGAIN)) {
      ::close(t.pipe_fd);
      t.pipe_fd = -1;
    }
    return;
  }
  t.partial.append(buf, static_cast<size_t>(n));
  size_t nl;
  while ((nl = t.partial.find('\n')) != std::string::npos) {
    const double f = std::atof(t.partial.substr(0, nl).c_str());
    if (std::isfinite(f)) t.fraction = std::max(t.fraction, std::min(1.0, std::max(0.0, f)));
    t.partial.erase(0, nl + 1);
  }
}

}  // namespace

int run_local(const Manifest& m, const LocalOptions& o) {
  const auto t0 = Clock::now();
  const std::string exe = o.executable.empty() ? self_executable() : o.executable;
  const int jobs = std::max(1, o.jobs);
  std::vector<std::string> why;
  const std::vector<size_t> todo = pending_shots(m, o.run.force, &why);
  const size_t skipped = m.shots.size() - todo.size();
  if (!o.run.quiet)
    std::fprintf(stderr, "facebooth batch: %s: %zu shots, %zu current (skipped), %zu to run on %d worker%s\n",
                 m.path.c_str(), m.shots.size(), skipped, todo.size(), jobs, jobs == 1 ? "" : "s");
  if (todo.empty()) return 0;
  std::error_code ec;
  fs::create_directories(m.logs_dir(), ec);
  if (ec) throw Error(m.logs_dir(), "cannot create the log folder (" + ec.message() + ")");

  std::vector<Task> tasks;
  std::map<std::string, int> prep_task;
  for (const auto& [dir, shot] : unprepared_targets(m, todo)) {
    Task t;
    t.prepare = true;
    t.shot = shot;
    t.log = (fs::path(m.logs_dir()) / ("prepare-" + fs::path(dir).filename().string() + ".log")).string();
    prep_task[dir] = static_cast<int>(tasks.size());
    tasks.push_back(t);
  }
  for (size_t i : todo) {
    Task t;
    t.shot = i;
    t.log = (fs::path(m.logs_dir()) / (m.shots[i].id + ".log")).string();
    const Shot& s = m.shots[i];
    if (s.target_is_video) {
      const auto it = prep_task.find(prepared_dir(m, s));
      if (it != prep_task.end()) t.needs = it->second;
    }
    tasks.push_back(t);
  }

  Progress progress("batch " + fs::path(m.path).filename().string(), static_cast<int64_t>(tasks.size()) * 1000,
                    o.run.quiet);
  int64_t shown = 0;
  size_t shots_done = 0;
  int failed = 0;
  auto running = [&] {
    int n = 0;
    for (const Task& t : tasks) n += t.state == Task::State::Running;
    return n;
  };
  for (;;) {
    // Start what may start.
    for (Task& t : tasks) {
      if (running() >= jobs) break;
      if (t.state != Task::State::Waiting) continue;
      if (t.needs >= 0) {
        const Task& dep = tasks[static_cast<size_t>(t.needs)];
        if (dep.state == Task::State::Failed) {  // its target could not be prepared: the shot fails without running
          const Shot& s = m.shots[t.shot];
          json rec = {{"id", s.id},         {"index", s.index},   {"status", "failed"},
                      {"source", s.source}, {"target", s.target}, {"output", s.output},
                      {"error", s.target + ": the target could not be prepared (" + dep.end + "; see " + dep.log + ")"},
                      {"finished", now_iso8601()}};
          update_record(m, rec);
          t.state = Task::State::Failed;
          ++failed;
          ++shots_done;
          if (!o.run.quiet)
            std::fprintf(stderr, "facebooth batch: shot '%s' failed: %s\n", s.id.c_str(),
                         rec["error"].get<std::string>().c_str());
          continue;
        }
        if (dep.state != Task::State::Done) continue;
      }
      start(t, m, o, exe);
    }
    if (running() == 0) break;
    // Wait for fractions or an exit (at most 200 ms: children are reaped below).
    std::vector<pollfd> fds;
    std::vector<Task*> owners;
    for (Task& t : tasks)
      if (t.state == Task::State::Running && t.pipe_fd >= 0) {
        fds.push_back({t.pipe_fd, POLLIN, 0});
        owners.push_back(&t);
      }
    if (!fds.empty() && ::poll(fds.data(), fds.size(), 200) > 0) {
      for (size_t k = 0; k < fds.size(); ++k)
        if (fds[k].revents & (POLLIN | POLLHUP | POLLERR)) read_fractions(*owners[k]);
    } else if (fds.empty()) {
      ::usleep(200 * 1000);
    }
    for (Task& t : tasks) {
      if (t.state != Task::State::Running) continue;
      int status = 0;
      const pid_t r = ::waitpid(t.pid, &status, WNOHANG);
      if (r == 0) continue;
      if (r < 0 && errno == EINTR) continue;
      while (t.pipe_fd >= 0) read_fractions(t, true);  // the rest of its lines (the write end is closed now)
      bool ok = r == t.pid && WIFEXITED(status) && WEXITSTATUS(status) == 0;
      t.end = r == t.pid ? ended(status) : "lost (waitpid failed)";
      t.fraction = 1;
      const double secs = seconds_since(t.started);
      if (t.prepare) {
        t.state = ok ? Task::State::Done : Task::State::Failed;
        if (!o.run.quiet)
          std::fprintf(stderr, "facebooth batch: prepared %s in %.1f s%s\n", m.shots[t.shot].target.c_str(), secs,
                       ok ? "" : (" FAILED: " + t.end + ", see " + t.log).c_str());
        continue;
      }
      ++shots_done;
      const Shot& s = m.shots[t.shot];
      json rec = record_of(read_results(m), s.id);
      const std::string recorded = rec.is_object() ? rec.value("status", "") : "";
      if (ok && recorded != "done") {
        ok = false;  // a worker that says it succeeded must have recorded so
        t.end = "exited 0 without recording the shot as done";
      }
      if (!ok && recorded != "failed") {
        // It ended without recording how: say so in its record.
        if (!rec.is_object()) rec = {{"id", s.id}, {"index", s.index}, {"source", s.source}, {"target", s.target},
                                  {"output", s.output}};
        rec["status"] = "failed";
        rec["error"] = "the worker " + t.end + " (see " + t.log + ")";
        rec["finished"] = now_iso8601();
        update_record(m, rec);
      }
      t.state = ok ? Task::State::Done : Task::State::Failed;
      if (!ok) ++failed;
      if (!o.run.quiet) {
        if (ok)
          std::fprintf(stderr, "facebooth batch: shot '%s' done in %.1f s (%zu/%zu)\n", s.id.c_str(), secs, shots_done,
                       todo.size());
        else
          std::fprintf(stderr, "facebooth batch: shot '%s' failed (%zu/%zu): %s\n", s.id.c_str(), shots_done,
                       todo.size(), rec.value("error", t.end).c_str());
      }
    }
    double units = 0;
    for (const Task& t : tasks)
      units += (t.state == Task::State::Done || t.state == Task::State::Failed ? 1.0 : t.fraction) * 1000;
    const auto now_units = static_cast<int64_t>(units);
    if (now_units > shown) {
      progress.advance(now_units - shown);
      shown = now_units;
    }
  }
  progress.finish();
  if (!o.run.quiet)
    std::fprintf(stderr, "facebooth batch: %zu run, %zu done, %d failed, %zu skipped; %.1f s\n", todo.size(),
                 todo.size() - static_cast<size_t>(failed), failed, skipped, seconds_since(t0));
  return failed;
}

}  // namespace facebooth::batch
