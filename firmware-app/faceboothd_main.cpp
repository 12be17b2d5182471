// faceboothd: the appliance daemon (button -> record take -> composite).
// A thin program over firmware-app/daemon (daemon.h): config, signals, exit codes.
//   faceboothd [-c CONFIG] [--check | --purge]
// Exit: 0 after SIGTERM/SIGINT, 1 on an Error (one line on stderr), 2 on bad arguments.
// --purge: the [privacy] retention now (retention.h) — requested deletions,
// expired takes and results — one line of what it removed, then exit; refused
// (exit 1) while a daemon runs on the same state folder (it purges itself).
#include <pthread.h>
#include <signal.h>
#include <systemd/sd-daemon.h>

#include <atomic>
#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>

#include "capture/camera.h"
#include "capture/status_led.h"
#include "capture/trigger.h"
#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/daemon.h"
#include "firmware-app/daemon/retention.h"
#include "pipeline/common/error.h"
#include "pipeline/common/malloc_arenas.h"

int main(int argc, char** argv) {
  facebooth::limit_malloc_arenas();  // first: it caps only the arenas made after it (malloc_arenas.h)
  CLI::App app{"faceboothd: the facebooth appliance daemon (docs/daemon.md)"};
  std::string config = "/etc/facebooth/faceboothd.toml";
  bool check = false;
  app.add_option("-c,--config", config, "configuration file (TOML)")->capture_default_str();
  app.add_flag("--check", check, "read and check the configuration, print nothing, exit 0 if it is good");
  bool purge_now = false;
  app.add_flag("--purge", purge_now,
               "apply the [privacy] retention now (requested deletions, expired takes and results), then exit")
      ->excludes("--check");
  CLI11_PARSE(app, argc, argv);

  // SIGTERM/SIGINT are taken by a thread with sigwait (blocked everywhere
  // else, inherited by every thread made after this).
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  // A file-size limit (LimitFSIZE=, ulimit -f) makes an over-long write fail
  // with EFBIG — a take or result that fails with one clear line, like a full
  // disk — instead of killing the daemon with SIGXFSZ mid-take.
  signal(SIGXFSZ, SIG_IGN);
  // From here a SIGTERM is a request to stop, never death: say so (systemctl
  // status shows it while the model and target load; the signal tests wait for
  // it — the mask alone is no sign, as library start-up code before main()
  // (lttng-ust, via libcamera) blocks every signal for a moment and a SIGTERM
  // pending then kills us).
  sd_notify(0, "STATUS=starting: loading the model and the target");

  try {
    facebooth::daemon::Config cfg = facebooth::daemon::load_config(config);
    if (check) {
      facebooth::daemon::check_output_dir(cfg);  // the daemon's own first step
      // The device specs too, opening nothing (a camera is built without I/O);
      // their errors are the config file's.
      const auto spec = [&](const char* key, const std::string& value, void (*check_one)(const std::string&)) {
        try {
          if (!value.empty()) check_one(value);
        } catch (const facebooth::Error& e) {
          throw facebooth::Error(cfg.file, std::string(key) + ": " + e.what());
        }
      };
      spec("camera.spec", cfg.camera, [](const std::string& s) { (void)facebooth::make_camera(s); });
      spec("trigger.spec", cfg.trigger, facebooth::check_trigger_spec);
      spec("led.spec", cfg.led, [](const std::string& s) { (void)facebooth::parse_status_led_spec(s); });
      return 0;
    }
    if (purge_now) {
      const facebooth::daemon::StateLock lock(cfg.state_dir);  // not beside a running daemon
      const facebooth::daemon::PurgeReport r = facebooth::daemon::purge(cfg);
      for (const auto& p : r.problems) std::fprintf(stderr, "faceboothd: warning: %s\n", p.c_str());
      std::printf("purged: %d takes, %d tracks, %d results, %d job records; %zu deleted at the visitor's request\n",
                  r.takes, r.tracks, r.results, r.records, r.visitor_deleted.size());
      return r.problems.empty() ? 0 : 1;
    }
    facebooth::daemon::Daemon daemon(std::move(cfg));
    std::atomic<bool> stop{false};
    std::thread signals([&] {
      int sig = 0;
      sigwait(&set, &sig);
      if (sig == SIGTERM || sig == SIGINT) {
        std::fprintf(stderr, "faceboothd: %s: stopping after the current step\n", sig == SIGTERM ? "SIGTERM" : "SIGINT");
        stop.store(true);
        daemon.wake();
      }
    });
    const int rc = daemon.run(stop);
    if (!stop.load()) pthread_kill(signals.native_handle(), SIGTERM);  // run() ended by itself: free the thread
    signals.join();
    return rc;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "faceboothd: %s\n", e.what());
    return 1;
  }
}

#if defined(__SANITIZE_ADDRESS__)
// ASan build only: GLib's one-time GStreamer allocation is not a leak of ours.
extern "C" const char* __lsan_default_suppressions() { return "leak:libglib-2.0.so\n"; }
#endif
