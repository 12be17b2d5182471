// Benchmark of `facebooth batch`: a 6-shot manifest over the
// ../shared/media clips (three targets, each shared by two shots) rendered
// with `--jobs N` against the same six shots as six sequential
// `facebooth replay`s (each tracking its target clip, as by hand), then the
// rerun with every shot current (target: under 1 s). Wall seconds, the CPU
// seconds of the child processes, and the 1-minute load average before and
// after each figure. One JSON object per line.
//   bench_batch [--jobs N] [--no-sequential] [--media DIR]
// Also the batch with `quality = false`, the like of `replay` (no quality report).
#include <sys/resource.h>
#include <sys/wait.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/common/error.h"
#include "pipeline/common/paths.h"

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

double load1() {
  double l[3] = {0, 0, 0};
  return getloadavg(l, 3) > 0 ? l[0] : -1;
}

double children_cpu_s() {
  rusage u{};
  getrusage(RUSAGE_CHILDREN, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

std::string q(const std::string& s) { return "'" + s + "'"; }

struct Timed {
  double wall_s = 0, cpu_s = 0, load_before = 0, load_after = 0;
  int status = 0;
};
Timed timed(const std::string& cmd) {
  Timed t;
  t.load_before = load1();
  const double c0 = children_cpu_s();
  const auto t0 = Clock::now();
  const int st = std::system(cmd.c_str());
  t.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  t.cpu_s = children_cpu_s() - c0;
  t.load_after = load1();
  t.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return t;
}

void print(const std::string& metric, const Timed& t, int jobs, const std::string& note) {
  const nlohmann::json j = {{"bench", "batch"},        {"metric", metric},          {"value", t.wall_s},
                            {"unit", "s"},             {"cpu_s", t.cpu_s},          {"jobs", jobs},
                            {"shots", 6},              {"load_before", t.load_before}, {"load_after", t.load_after},
                            {"exit_status", t.status}, {"note", note}};
  std::printf("%s\n", j.dump().c_str());
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) try {
  int jobs = 2;
  bool sequential = true;
  std::string media = std::string(FACEBOOTH_BENCH_SHARED) + "/media";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--jobs") && i + 1 < argc) jobs = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--no-sequential")) sequential = false;
    else if (!std::strcmp(argv[i], "--media") && i + 1 < argc) media = argv[++i];
    else throw facebooth::Error(argv[i], "usage: bench_batch [--jobs N] [--no-sequential] [--media DIR]");
  }
  const std::string fb = facebooth::executable_dir() + "/facebooth";
  const std::string d10 = media + "/clip_lp_d10_woman_selfie_talking.mp4", vr4 = media + "/clip_vr_4_woman_bluebg_talking.mp4",
                    d18 = media + "/clip_lp_d18_man_greybg_expressions.mp4",
                    grid = media + "/clip_grid_swiz3n_man_bluebg_talking_lowres.mpg";
  for (const auto& c : {d10, vr4, d18, grid})
    if (!fs::exists(c)) throw facebooth::Error(c, "clip missing (bench_batch reads ../shared/media)");
  // Six shots, three targets, each target shared by two shots.
  const std::vector<std::array<std::string, 3>> shots = {
      {"d18-into-vr4", d18, vr4}, {"grid-into-vr4", grid, vr4}, {"vr4-into-d18", vr4, d18},
      {"d10-into-d18", d10, d18}, {"vr4-into-grid", vr4, grid}, {"d18-into-grid", d18, grid}};
  const fs::path dir = fs::temp_directory_path() / "facebooth-bench-batch";
  fs::remove_all(dir);
  fs::create_directories(dir / "seq");
  std::ofstream m(dir / "shots.toml");
  for (const auto& s : shots)
    m << "[[shot]]\nid = \"" << s[0] << "\"\nsource = \"" << s[1] << "\"\ntarget = \"" << s[2] << "\"\noutput = \"out/"
      << s[0] << ".mp4\"\n";
  m.close();
  const std::string batch = q(fb) + " batch " + q((dir / "shots.toml").string()) + " --jobs " + std::to_string(jobs);
  print("batch_wall", timed(batch + " -q"), jobs,
        "prepare 3 targets once, 6 shots in child processes, quality figures (identity every 10th frame) per shot");
  print("batch_rerun_wall", timed(batch), jobs, "every shot current: hashes checked, nothing rendered");
  // The same shots without the quality report: what `facebooth replay` does, for the comparison.
  {
    std::ifstream in(dir / "shots.toml");
    std::string text((std::istreambuf_iterator<char>(in)), {});
    for (size_t p = 0; (p = text.find("output = \"out/", p)) != std::string::npos;) text.replace(p, 14, "output = \"noq/");
    std::ofstream(dir / "noquality.toml") << "[defaults]\nquality = false\n" << text;
  }
  print("batch_no_quality_wall",
        timed(q(fb) + " batch " + q((dir / "noquality.toml").string()) + " --jobs " + std::to_string(jobs) + " -q"), jobs,
        "the same 6 shots with quality = false (no quality report, as `facebooth replay`)");
  if (sequential) {
    std::string cmd;
    for (const auto& s : shots)
      cmd += q(fb) + " replay -q --source " + q(s[1]) + " --target " + q(s[2]) + " -o " +
             q((dir / "seq" / (s[0] + ".mp4")).string()) + " && ";
    cmd += "true";
    print("sequential_replays_wall", timed(cmd), 1, "six `facebooth replay`s one after another, each tracking its target");
  }
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_batch: %s\n", e.what());
  return 1;
}
