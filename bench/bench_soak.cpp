// bench_soak: many consecutive takes through the daemon, looking for leaks.
// A small generated fixture (320x320, short) is the fake
// camera and the prepared target; every take goes through Daemon::take_now()
// — the path a button press takes: record (tracked on the fly), replay into
// the target, quality report, job record. After each take it reads
// /proc/self/status (VmRSS, VmHWM = peak RSS, Threads) and counts
// /proc/self/fd, and malloc's own figures (mallinfo2: in use, held free).
// The pass criteria: no failed take, peak RSS growth from take 10
// to the last under 5 %, no fd or thread growth.
// Prints JSON lines: one every --every takes, then the summary metrics; exit
// 1 if a criterion fails.
//   bench_soak [--takes 100] [--frames 20] [--size 320] [--every 10] [--pace fast|real]
#include <malloc.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "capture/clock.h"
#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/daemon.h"
#include "bench/bench_fixture.h"
#include "fixtures/fixtures.h"
#include "pipeline/common/malloc_arenas.h"
#include "pipeline/media/media.h"
#include "pipeline/model/model.h"
#include "pipeline/replay/replay.h"

using namespace facebooth;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct ProcStatus {
  int64_t rss_kb = 0, hwm_kb = 0, threads = 0, fds = 0;
  // glibc malloc, every arena (mallinfo2): in use (heap chunks + mmapped
  // blocks) and held free — free memory malloc keeps rather than returns is
  // RSS that grows with fragmentation, not with what the daemon holds.
  int64_t malloc_used_kb = 0, malloc_free_kb = 0;
};

ProcStatus proc_status() {
  ProcStatus p;
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::string key;
    int64_t v = 0;
    ss >> key >> v;
    if (key == "VmRSS:") p.rss_kb = v;
    if (key == "VmHWM:") p.hwm_kb = v;
    if (key == "Threads:") p.threads = v;
  }
  const struct mallinfo2 m = mallinfo2();
  p.malloc_used_kb = static_cast<int64_t>((m.uordblks + m.hblkhd) / 1024);
  p.malloc_free_kb = static_cast<int64_t>(m.fordblks / 1024);
  std::error_code ec;
  for (auto it = fs::directory_iterator("/proc/self/fd", ec); !ec && it != fs::directory_iterator(); ++it) ++p.fds;
  return p;
}

// The process's threads by name (/proc/self/task/*/comm), e.g. {"faceboothd": 1, "gmain": 1}.
json thread_names() {
  json names = json::object();
  std::error_code ec;
  for (auto it = fs::directory_iterator("/proc/self/task", ec); !ec && it != fs::directory_iterator(); ++it) {
    std::ifstream in(it->path() / "comm");
    std::string name;
    if (!std::getline(in, name)) continue;
    names[name] = names.value(name, 0) + 1;
  }
  return names;
}

// glibc malloc's arenas (malloc_info's <heap> elements): the main one plus
// one a thread got while M_ARENA_MAX allowed more.
int malloc_arenas() {
  char* text = nullptr;
  size_t size = 0;
  FILE* f = open_memstream(&text, &size);
  if (!f) return -1;
  malloc_info(0, f);
  std::fclose(f);
  int n = 0;
  for (const char* p = text; (p = std::strstr(p, "<heap nr=")) != nullptr; ++p) ++n;
  std::free(text);
  return n;
}

json load_average() {
  double l[3] = {0, 0, 0};
  if (getloadavg(l, 3) != 3) return nullptr;
  return json::array({l[0], l[1], l[2]});
}

double pct(int64_t from, int64_t to) { return from > 0 ? 100.0 * static_cast<double>(to - from) / from : 0; }

}  // namespace

int main(int argc, char** argv) {
  // As faceboothd's main() does, before any thread: the fixture's encoder
  // and detector threads below came first and made 9 arenas, which the
  // Daemon's own call could no longer take back (an M_ARENA_MAX caps only
  // arenas made after it): peak RSS 338 -> 362 MB (+7 %) from take 10 to 50,
  // malloc's held free memory 165 MB; capped from the start, 291 MB flat, 50 MB.
  limit_malloc_arenas();
  int takes = 100, frames = 20, size = 320, every = 10;
  std::string pace = "fast";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--takes")) takes = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--frames")) frames = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--size")) size = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--every")) every = std::max(1, std::atoi(argv[i + 1]));
    if (!std::strcmp(argv[i], "--pace")) pace = argv[i + 1];
  }
  const int baseline_take = std::min(10, takes);
  const fs::path dir = fs::temp_directory_path() / ("facebooth-bench-soak-" + std::to_string(getpid()));
  try {
    fs::create_directories(dir);
    {
      LandmarkDetector detector;
      bench::write_fixture_clips(dir, size, size, frames, detector);
    }
    std::ofstream(dir / "presses.txt").flush();
    // The camera loops the source, so any take length works.
    const daemon::Config cfg = daemon::parse_config(
        "[camera]\nspec = \"file:" + (dir / "clips" / "source.mp4").string() + "?loop=1&pace=" + pace +
            "\"\n[trigger]\nspec = \"script:" + (dir / "presses.txt").string() + "\"\n[targets]\nfolders = [\"" +
            (dir / "prepared").string() + "\"]\n[paths]\noutput = \"" + (dir / "output").string() +
            "\"\nstate = \"" + (dir / "state").string() + "\"\n[replay]\naudio = \"none\"\n",
        "bench_soak.toml");
    daemon::Daemon d(cfg);

    ProcStatus base, last;
    int failed = 0;
    double seconds = 0;
    const int64_t t0 = steady_now_us();
    for (int k = 1; k <= takes; ++k) {
      const int64_t t = steady_now_us();
      const daemon::Job job = d.take_now();
      const double s = static_cast<double>(steady_now_us() - t) * 1e-6;
      seconds += s;
      if (job.state != daemon::Job::State::Done) {
        ++failed;
        std::fprintf(stderr, "bench_soak: take %d (%s) failed: %s\n", k, job.id.c_str(), job.error.c_str());
      }
      // Results are not what is measured: keep the disk small.
      std::error_code ec;
      fs::remove(job.output, ec);
      fs::remove(job.take, ec);
      fs::remove(job.track, ec);
      last = proc_status();
      if (k == baseline_take) base = last;
      if (k % every == 0 || k == takes) {
        std::printf("%s\n", json{{"bench", "soak"},
                                 {"metric", "take"},
                                 {"value", k},
                                 {"unit", "takes"},
                                 {"take_s", s},
                                 {"failed", failed},
                                 {"rss_kb", last.rss_kb},
                                 {"peak_rss_kb", last.hwm_kb},
                                 {"threads", last.threads},
                                 {"fds", last.fds},
                                 {"malloc_used_kb", last.malloc_used_kb},
                                 {"malloc_free_kb", last.malloc_free_kb},
                                 {"malloc_arenas", malloc_arenas()},
                                 {"load_average", load_average()}}
                                .dump()
                                .c_str());
        std::fflush(stdout);
      }
    }
    const double total_s = static_cast<double>(steady_now_us() - t0) * 1e-6;
    const json context = {{"takes", takes},
                          {"frames", frames},
                          {"size", size},
                          {"pace", pace},
                          {"from_take", baseline_take},
                          {"hardware_threads", std::thread::hardware_concurrency()},
                          {"load_average", load_average()}};
    const auto line = [&](const std::string& metric, double value, const std::string& unit, const json& extra) {
      json j = {{"bench", "soak"}, {"metric", metric}, {"value", value}, {"unit", unit}};
      j.update(context);
      j.update(extra);
      std::printf("%s\n", j.dump().c_str());
    };
    const double hwm_growth = pct(base.hwm_kb, last.hwm_kb);
    const double rss_growth = pct(base.rss_kb, last.rss_kb);
    line("failed_takes", failed, "takes", {{"limit", 0}});
    line("peak_rss_growth_pct", hwm_growth, "%",
         {{"limit", 5.0}, {"peak_rss_kb_from", base.hwm_kb}, {"peak_rss_kb_to", last.hwm_kb}});
    line("rss_growth_pct", rss_growth, "%", {{"rss_kb_from", base.rss_kb}, {"rss_kb_to", last.rss_kb}});
    line("fd_growth", static_cast<double>(last.fds - base.fds), "fds", {{"limit", 0}, {"fds", last.fds}});
    line("thread_growth", static_cast<double>(last.threads - base.threads), "threads",
         {{"limit", 0}, {"threads", last.threads}, {"by_name", thread_names()}});
    line("mean_take_s", seconds / std::max(1, takes), "s", {{"total_s", total_s}});
    fs::remove_all(dir);
    const bool pass = failed == 0 && hwm_growth < 5.0 && last.fds <= base.fds && last.threads <= base.threads;
    if (!pass) std::fprintf(stderr, "bench_soak: FAILED (see the metrics above)\n");
    return pass ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_soak: %s\n", e.what());
    std::error_code ec;
    fs::remove_all(dir, ec);
    return 1;
  }
}
