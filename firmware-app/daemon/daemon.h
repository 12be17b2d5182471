// faceboothd: the appliance's state machine over the replay pipeline.
//
// Contract: Daemon(config) loads the model and the landmark detector, builds
// the camera, trigger and LED from their specs (capture/), checks the active
// target (load_target: a prepared folder) and the audio elements — every
// problem is an Error before anything runs. run(stop) then:
//   1. finishes unfinished jobs (job.h: recorded/processing → replay again;
//      recording → failed, "interrupted during recording"), removes stale
//      temporaries, runs the retention purge (retention.h: a deletion a crash
//      cut short is finished here), and tells systemd READY=1;
//   2. idle: waits for a press; recording: record_take() (recorder.h), take
//      and track saved, job "recorded"; processing: replay(load_source(take,
//      track), load_target(target), <output>/<id>.mp4, options) — the same
//      call `facebooth replay` makes; then idle again. A failed take (camera
//      failed, no face, replay error) is kept with its reason (job "failed",
//      status last_error, state "error" then "idle").
//      Between takes, the purge runs again every privacy.purge_every_min,
//      and within 200 ms of a visitor's "delete my video" (the kiosk page).
//      With privacy.keep_takes_h = 0 a take and its track are deleted as
//      soon as its job ends (done: after the result and its report).
//   3. returns when `stop` becomes true (checked between takes and every
//      200 ms while idle; a take in progress is finished first, processing is
//      left to the job record: the next start completes it).
// Status (status.h) and, if configured, the GET /status server
// (status_server.h) show every step; with [share] listen, the LAN listener
// serves the results' links (share.h); the LED shows off/on/blink; the systemd
// watchdog is fed while the state machine makes progress.
// Memory: the constructor limits the process to two glibc malloc arenas
// (M_ARENA_MAX; an explicit MALLOC_ARENA_MAX wins) and every take ends with
// malloc_trim(0), so the peak RSS stays flat over many takes (bench_soak).
// One daemon a state folder (StateLock, retention.h): a second is an Error.
// Threads: run() on one thread; `stop` may be set from any thread, then
// call wake() so a wait on the button returns.
#pragma once

#include <atomic>
#include <memory>
#include <string>

#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/job.h"

namespace facebooth::daemon {

class Daemon {
 public:
  explicit Daemon(Config config);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  int run(const std::atomic<bool>& stop);
  void wake();  // any thread: wakes a wait on the trigger (after `stop` is set)

  // One take now, as if the button was pressed (the bench; run() calls the
  // same on a press): recording then processing; returns the final record.
  Job take_now();
  // Replays one recorded job (state recorded/processing) and saves its record.
  void process(Job& job, int64_t take_end_us = 0);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace facebooth::daemon
