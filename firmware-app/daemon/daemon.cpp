// faceboothd state machine: idle -> recording -> processing -> idle (daemon.h).
#include "firmware-app/daemon/daemon.h"

#include <malloc.h>
#include <syslog.h>
#include <systemd/sd-daemon.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "capture/camera.h"
#include "capture/clock.h"
#include "capture/status_led.h"
#include "capture/trigger.h"
#include "firmware-app/daemon/audio_capture.h"
#include "firmware-app/daemon/kiosk.h"
#include "firmware-app/daemon/journal.h"
#include "firmware-app/daemon/recorder.h"
#include "firmware-app/daemon/retention.h"
#include "firmware-app/daemon/share.h"
#include "firmware-app/daemon/status.h"
#include "firmware-app/daemon/status_server.h"
#include "pipeline/common/error.h"
#include "pipeline/common/malloc_arenas.h"
#include "pipeline/identity/identity.h"
#include "pipeline/quality/quality.h"
#include "pipeline/replay/replay.h"

namespace facebooth::daemon {

namespace fs = std::filesystem;

namespace {

const char* retime_name(RetimeDirection d) {
  switch (d) {
    case RetimeDirection::SourceToTarget: return "source";
    case RetimeDirection::TargetToSource: return "target";
    default: return "off";
  }
}
const char* audio_name(AudioChoice a) {
  return a == AudioChoice::Target ? "target" : a == AudioChoice::Source ? "source" : "none";
}
double seconds_since(int64_t us) { return static_cast<double>(steady_now_us() - us) * 1e-6; }

// Feeds the systemd watchdog from its own thread while the state machine
// shows signs of life (alive() within one watchdog interval): a replay stuck
// for longer than WatchdogSec gets the daemon restarted, and the job record
// lets the restart try again.
class Watchdog {
 public:
  Watchdog() {
    uint64_t usec = 0;
    if (sd_watchdog_enabled(0, &usec) <= 0 || usec == 0) return;
    interval_us_ = static_cast<int64_t>(usec);
    alive();
    thread_ = std::thread([this] { run(); });
    std::fprintf(stderr, "faceboothd: watchdog every %.1f s\n", static_cast<double>(interval_us_) * 0.5e-6);
  }
  ~Watchdog() {
    {
      std::lock_guard lock(mu_);
      quit_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  void alive() { last_.store(steady_now_us()); }

 private:
  void run() {
    std::unique_lock lock(mu_);
    while (!cv_.wait_for(lock, std::chrono::microseconds(interval_us_ / 2), [&] { return quit_; })) {
      if (steady_now_us() - last_.load() < interval_us_) sd_notify(0, "WATCHDOG=1");
    }
  }
  int64_t interval_us_ = 0;
  std::atomic<int64_t> last_{0};
  std::mutex mu_;
  std::condition_variable cv_;
  bool quit_ = false;
  std::thread thread_;
};

// Memory over thousands of takes (bench_soak's criterion: peak RSS growth
// under 5 % from take 10 to 100). Every take makes short-lived threads (the
// tracker, GStreamer's and FFmpeg's, OpenCV's pool) and glibc gives threads
// arenas of their own, up to 8 a core; each keeps what a take freed and
// fragments, so the peak crept up take after take (bench_soak, takes 10 to
// 100: +13.3 %, 376 -> 426 MB). Measured alone, two arenas (unless
// MALLOC_ARENA_MAX says otherwise) kept the peak flat (+0.1 %) but not the
// RSS between takes (+7.6 %); returning what a take freed (malloc_trim, a
// few ms) held the RSS (+2.3 %) but not the peak (+3.3 %). Both: peak +0.0 %
// (317 MB), RSS between takes 235 -> 179 MB.
// (limit_malloc_arenas: pipeline/common/malloc_arenas.h.)
struct TrimAfterTake {
  ~TrimAfterTake() { malloc_trim(0); }
};

// The config, once its output folder is known to hold no input (config.h):
// before the model or any device is loaded.
Config checked(Config c) {
  check_output_dir(c);
  return c;
}

}  // namespace

struct Daemon::Impl {
  Config cfg;
  // One faceboothd a state folder (retention.h): taken once the config's
  // inputs are known good, with the folders, so a bad start leaves no lock file.
  std::optional<StateLock> state_lock;
  FaceModel model;
  LandmarkDetector detector;
  std::unique_ptr<Camera> camera;
  std::unique_ptr<Trigger> trigger;
  std::unique_ptr<StatusLed> led;
  StatusBoard status;
  std::unique_ptr<ShareLinks> share_links;    // with [share] listen (share.h): before the listener and the kiosk
  std::unique_ptr<ShareServer> share_server;
  std::unique_ptr<Kiosk> kiosk;  // with status.listen: the kiosk page's routes (kiosk.h); before the server
  std::unique_ptr<StatusServer> server;
  Watchdog watchdog;
  double take_length_s = 0;
  std::optional<FaceDescriptorNet> descriptor_net;  // for the take's quality report; none: no identity figures
  std::string no_descriptor_net;                    // why not
  std::map<std::string, std::optional<FaceDescriptor>> target_references;  // per target folder: described once
  // The active prepared target kept ready between takes: its track
  // is read again only when its target.json changes (a re-prepare).
  std::optional<TrackedClip> ready_target;
  std::string ready_target_dir;
  fs::file_time_type ready_target_time;
  // Retention (retention.h): a visitor's deletion asks for a purge at once;
  // otherwise every purge_every_min.
  std::atomic<bool> purge_now{false};
  int64_t next_purge_us = 0;

  explicit Impl(Config c)
      : cfg(checked(std::move(c))),
        model(FaceModel::load(cfg.model.empty() ? FaceModel::default_path() : cfg.model)),
        detector(cfg.predictor.empty() ? LandmarkDetector::kDefaultPredictor : cfg.predictor),
        status(cfg.state_dir) {
    camera = make_camera(cfg.camera);
    trigger = make_trigger(cfg.trigger);
    KioskTrigger* page_button = nullptr;  // with a status server, the kiosk page is one more button
    if (cfg.status.kind != StatusEndpoint::Kind::None) {
      auto t = std::make_unique<KioskTrigger>(std::move(trigger));
      page_button = t.get();
      trigger = std::move(t);
    }
    if (!cfg.led.empty()) led = make_status_led(cfg.led);
    if (!cfg.audio_capture.empty()) check_audio_capture(cfg.audio_capture);
    // The active target must be a prepared folder (its track is not recomputed per take).
    if (!fs::exists(fs::path(cfg.active_target) / "target.json")) {
      throw Error(cfg.active_target, "not a prepared target (no target.json; run `facebooth prepare`)");
    }
    const TrackedClip target = target_for(cfg.active_target);
    // Folders are made once the config's inputs are known good: a bad start leaves nothing behind.
    fs::create_directories(cfg.output_dir);
    fs::create_directories(fs::path(cfg.state_dir) / "takes");
    state_lock.emplace(cfg.state_dir);
    const double fps = target.track.fps > 0 ? target.track.fps : 30;
    take_length_s = cfg.take_length_s > 0 ? cfg.take_length_s : static_cast<double>(target.track.frames.size()) / fps;
    try {
      descriptor_net.emplace();
    } catch (const Error& e) {
      no_descriptor_net = e.what();
      std::fprintf(stderr, "faceboothd: no identity figures in the take reports (%s)\n", e.what());
    }
    if (cfg.status.kind != StatusEndpoint::Kind::None) {
      if (cfg.share.enabled) {
        share_server = std::make_unique<ShareServer>(cfg.share);
        share_links = std::make_unique<ShareLinks>(cfg.share, share_server->port());
        share_server->serve(*share_links);
      }
      KioskHooks hooks;
      hooks.share = share_links.get();
      hooks.delete_take = [this](const std::string& id) {
        request_deletion(cfg.state_dir, id);  // from here the deletion survives a crash
        purge_now = true;                     // carried out between takes, within 200 ms when idle
      };
      kiosk = std::make_unique<Kiosk>(
          cfg, *camera, *page_button, detector, [this] { return status.json(); },
          [this] { return status.get().last_result; }, &model, std::move(hooks));
      server = std::make_unique<StatusServer>(cfg.status, [this] { return status.json(); }, kiosk.get());
    }
  }

  TrackedClip target_for(const std::string& dir) {
    std::error_code ec;
    const fs::file_time_type when = fs::last_write_time(fs::path(dir) / "target.json", ec);
    if (ready_target && !ec && dir == ready_target_dir && when == ready_target_time) return *ready_target;
    TrackedClip t = load_target(dir, model, detector, true);
    if (!ec) {
      ready_target = t;
      ready_target_dir = dir;
      ready_target_time = when;
    }
    return t;
  }

  void set_led(StatusLed::Mode m) {
    if (led) led->set(m);
  }

  // Never throws: a record that cannot be written (a full disk) is said on
  // stderr, and the booth goes on (a restart then sees the older record).
  void save_job_or_warn(const Job& job) {
    try {
      save_job(cfg.state_dir, job);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "faceboothd: warning: %s: job record not saved (%s)\n", job.id.c_str(), e.what());
    }
  }

  void fail(Job& job, const std::string& why) {
    job.state = Job::State::Failed;
    job.error = why;
    job.finished = now_iso8601();
    save_job_or_warn(job);
    status.error(job.id + ": " + why);
    status.set_state("error", why, job.id);
    if (cfg.privacy.keep_takes_h == 0) forget_take_or_warn(job);
  }

  // keep_takes_h = 0: the raw take and its track go as soon as the job ends.
  void forget_take_or_warn(Job& job) {
    try {
      forget_take(cfg, job, "retention");
    } catch (const std::exception& e) {  // the next purge tries again
      log_line(LOG_WARNING, job.id, std::string("warning: take not deleted yet: ") + e.what());
    }
  }

  // The retention purge (retention.h), on this thread between takes.
  void run_purge() {
    const PurgeReport r = purge(cfg);
    for (const std::string& id : r.visitor_deleted) {
      status.deleted(id, (fs::path(cfg.output_dir) / (id + ".mp4")).string());
      if (kiosk) kiosk->forget_visitor();
    }
    if (share_links) {  // a deleted video's links die with it
      for (const std::string& id : r.visitor_deleted) share_links->revoke(id);
      for (const std::string& p : r.results_removed) share_links->revoke(fs::path(p).stem().string());
    }
    for (const std::string& p : r.problems) log_line(LOG_WARNING, "", "warning: retention: " + p);
    status.purged(r.files(), r.results_removed);
    next_purge_us = steady_now_us() + static_cast<int64_t>(cfg.privacy.purge_every_min * 60e6);
  }

  // The job's replay options (its record's, so a resumed job replays as it was asked).
  ReplayOptions replay_options(const Job& job) {
    ReplayOptions o;
    o.mask = job.mask;
    o.retime = parse_retime_direction(job.retime);
    o.audio = parse_audio_choice(job.audio);
    o.method = parse_blend_method(job.method);
    o.colour = parse_colour_mode(job.colour);
    o.membrane = parse_membrane_kind(job.membrane);
    if (job.parse != "on" && job.parse != "off") throw Error(job.parse, "replay.parse: expected on or off");
    o.parse = job.parse == "on";
    o.crf = job.crf;
    o.core_rings = job.core_rings;
    o.quiet = true;
    return o;
  }

  // stream: the take's streaming replay (replay.stream), fed while it
  // recorded; its result, or the whole-clip replay where it has none.
  void process(Job& job, int64_t take_end_us, StreamingReplay* stream = nullptr) {
    const int64_t t0 = take_end_us > 0 ? take_end_us : steady_now_us();
    job.state = Job::State::Processing;
    save_job_or_warn(job);  // "recorded" is resumed the same way if this one is not written
    status.set_state("processing", "replay into " + job.target, job.id);
    set_led(StatusLed::Mode::Blink);
    watchdog.alive();
    try {
      check_job_paths(job);
      std::optional<ReplayResult> streamed;
      if (stream) {
        try {
          streamed = stream->finish();
        } catch (const std::exception& e) {  // the take is on disk: replayed whole instead
          log_line(LOG_WARNING, job.id, std::string("warning: streaming replay failed (") + e.what() +
                                            "); replaying the whole take");
        }
      }
      job.streamed = streamed.has_value();
      std::optional<Track> track;
      if (!job.track.empty() && fs::exists(job.track)) track = Track::load(job.track, &model);
      if (track && track->tracked_count() == 0) throw Error(job.take, "no face found in any frame");
      TrackedClip source;
      if (!streamed) source = load_source(job.take, model, detector, track ? &*track : nullptr, true);
      if (!streamed && source.track.tracked_count() == 0) throw Error(job.take, "no face found in any frame");
      TrackedClip target = target_for(job.target);
      ReplayOptions o = replay_options(job);
      o.on_progress = [this](const std::string& stage, double fraction) {
        watchdog.alive();
        status.set_progress(fraction, stage);
      };
      const ReplayResult rr = streamed ? *streamed : replay(source, target, job.output, o, model);
      job.state = Job::State::Done;
      job.error.clear();
      job.finished = now_iso8601();
      job.processing_s = seconds_since(t0);
      save_job(cfg.state_dir, job);  // done: the output is there; its report follows
      std::string stages;
      for (const auto& [stage, sec] : rr.stage_seconds) stages += " " + stage + " " + std::to_string(sec).substr(0, 5);
      std::string how = "whole clip";
      if (streamed) {  // what the streaming replay had left when the take ended
        const auto metric = [&](const char* k) { return rr.metrics.count(k) ? rr.metrics.at(k) : 0.0; };
        how = "streamed, " + std::to_string(std::llround(metric("stream_frames_left_at_end"))) + " frames left and " +
              std::to_string(std::llround(metric("stream_queued_at_end"))) + " queued at the take's end";
      }
      std::fprintf(stderr, "faceboothd: %s done: %s (%lld frames, %.2f s after the take, %s; replay s:%s)\n",
                   job.id.c_str(), job.output.c_str(), static_cast<long long>(rr.frames), job.processing_s,
                   how.c_str(), stages.c_str());
      status.result(job.output);  // the result is shown now; its report (seconds) follows in the record
      if (streamed) source = load_source(job.take, model, detector, track ? &*track : nullptr, true);
      job.quality = take_quality(job, source, target, rr.retime);
      try {
        save_job(cfg.state_dir, job);
      } catch (const std::exception& e) {  // the take is done and recorded so; only its report is lost
        std::fprintf(stderr, "faceboothd: %s: quality report not saved (%s)\n", job.id.c_str(), e.what());
      }
      if (cfg.privacy.keep_takes_h == 0) forget_take_or_warn(job);  // the result and its report are written
    } catch (const std::exception& e) {
      fail(job, e.what());
    }
    set_led(StatusLed::Mode::Off);
    status.set_state("idle", "waiting for the button");
  }

  // The take's quality report (pipeline/quality) for its job record — the
  // figures a kiosk can use to ask for a retake. Never throws: a report that
  // cannot be made is {"error": why}, and the take stays done. Cheap: the
  // descriptor every kQualityStride frames (~0.17 s a call on the loaded 2-core
  // dev machine) plus 5 of the take's for its reference (the target's is
  // described once per target), the clips streamed from their files again.
  nlohmann::json take_quality(const Job& job, const TrackedClip& source, const TrackedClip& target,
                              const RetimeMap& retime) {
    constexpr int kQualityStride = 10;
    try {
      const int64_t t0 = steady_now_us();
      status.set_progress(0, "quality");
      watchdog.alive();
      QualityOptions qo;
      qo.identity_stride = kQualityStride;
      qo.reference_frames = 5;
      qo.on_progress = [this](double fraction) {
        watchdog.alive();
        status.set_progress(fraction, "quality");
      };
      const bool by_map = retime.direction == RetimeDirection::TargetToSource;
      // Streamed from the files (replay() keeps no frames), except the target
      // when result frames map to its frames out of order: then decoded whole.
      TrackedClip mapped_target;
      if (by_map) {
        mapped_target = target;
        mapped_target.load_frames();
      }
      const TrackedClip& tc = by_map ? mapped_target : target;
      const QualityClip s{source.video, &source.track, &source.frames, std::nullopt};
      QualityClip t{tc.video, &tc.track, &tc.frames, std::nullopt};
      if (descriptor_net) {  // the target is the same take after take: its reference is described once
        auto it = target_references.find(job.target);
        if (it == target_references.end())
          it = target_references.emplace(job.target, reference_descriptor(t, *descriptor_net, qo.reference_frames)).first;
        t.reference = it->second;
      }
      QualityReport r = evaluate_result(job.output, t, &s, model, descriptor_net ? &*descriptor_net : nullptr, qo,
                                        by_map ? &retime.map : nullptr);
      if (!descriptor_net) r.identity_note = "identity unavailable: " + no_descriptor_net;
      nlohmann::json j = to_json(r);
      j["identity_stride"] = kQualityStride;
      j["seconds"] = seconds_since(t0);
      return j;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "faceboothd: %s: no quality report (%s)\n", job.id.c_str(), e.what());
      return {{"error", e.what()}};
    }
  }

  Job take(const TriggerEvent& press) {
    const TrimAfterTake trim;  // whichever way the take ends
    Job job;
    job.id = new_job_id(cfg.state_dir, cfg.output_dir);
    job.take = (fs::path(cfg.state_dir) / "takes" / (job.id + ".mp4")).string();
    job.track = (fs::path(cfg.state_dir) / "takes" / (job.id + ".track.json")).string();
    job.target = kiosk ? kiosk->active_target() : cfg.active_target;
    const double length_s = kiosk && kiosk->take_length_s() > 0 ? kiosk->take_length_s() : take_length_s;
    job.output = (fs::path(cfg.output_dir) / (job.id + ".mp4")).string();
    job.mask = cfg.mask;
    job.retime = retime_name(cfg.retime);
    job.audio = audio_name(cfg.audio);
    job.method = to_string(cfg.method);
    job.colour = to_string(cfg.colour);
    job.membrane = to_string(cfg.membrane);
    job.parse = cfg.parse ? "on" : "off";
    job.crf = cfg.crf;
    job.core_rings = cfg.core_rings;
    job.created = now_iso8601();
    try {
      save_job(cfg.state_dir, job);  // no record, no crash safety: no take (a full disk says so here)
    } catch (const std::exception& e) {
      job.take.clear();
      job.track.clear();
      fail(job, std::string("cannot start a take: ") + e.what());
      status.set_state("idle", "waiting for the button");
      return job;
    }
    char detail[64];
    std::snprintf(detail, sizeof detail, "%.1f s take", length_s);
    status.set_state("recording", detail, job.id);
    set_led(StatusLed::Mode::On);

    TakeRequest rq;
    rq.take_path = job.take;
    rq.length_s = length_s;
    rq.queue_frames = cfg.track_queue_frames;
    rq.camera_timeout_s = cfg.camera_timeout_s;
    rq.audio_capture = cfg.audio_capture;
    rq.started_by_us = press.time_us;
    rq.on_frame = [&](int64_t recorded, int64_t length) {
      watchdog.alive();
      const double fps = static_cast<double>(length) / length_s;
      status.set_progress(static_cast<double>(recorded) / static_cast<double>(length), "recording",
                          static_cast<double>(length - recorded) / fps);
    };
    struct GiveCameraBack {  // to the kiosk preview once the take is processed, however it ends
      Kiosk* k;
      ~GiveCameraBack() {
        if (k) k->resume_camera();
      }
    } give_back{kiosk.get()};
    if (kiosk) {
      kiosk->pause_camera();
      kiosk->take_started();
      rq.on_image = [k = kiosk.get()](const cv::Mat& img) { k->frame(img); };
      rq.on_tracked = [k = kiosk.get()](const FaceState& s) { k->tracked(s.tracked ? &s.landmarks : nullptr); };
      rq.on_tracked_frame = [k = kiosk.get()](const Frame& f, const FaceState& s, const Eigen::VectorXf& id) {
        k->tracked_frame(f, s, id);
      };
    }
    // replay.stream: the composite made while the take records, fed the
    // tracker's frames; made as the camera starts (its fps is the take's).
    std::unique_ptr<StreamingReplay> stream;
    if (cfg.stream) {
      try {
        const ReplayOptions ro = replay_options(job);
        const std::string why = stream_unsupported(ro);
        if (!why.empty()) {
          log_line(LOG_INFO, job.id, "whole-clip replay: " + why);
        } else {
          rq.on_started = [&, ro](double fps) {
            try {
              stream = std::make_unique<StreamingReplay>(target_for(job.target), job.take, fps, job.output, ro,
                                                         StreamOptions{}, model);
            } catch (const std::exception& e) {  // the take goes on; replayed whole after it
              log_line(LOG_WARNING, job.id, std::string("warning: no streaming replay (") + e.what() + ")");
            }
          };
          rq.on_tracked_take = [&stream](const Frame& f, const FaceState& st, const Eigen::VectorXf& id,
                                         const Eigen::Matrix3Xf& offsets) {
            if (stream) stream->push(f, st, id, offsets);
          };
        }
      } catch (const std::exception& e) {
        log_line(LOG_WARNING, job.id, std::string("warning: no streaming replay (") + e.what() + ")");
      }
    }
    const TakeResult r = record_take(*camera, *trigger, model, detector, rq);
    set_led(StatusLed::Mode::Off);
    job.frames = r.frames;
    job.filled_frames = r.filled;
    job.tracked_live = r.tracked_live;
    if (!r.error.empty()) {
      if (r.take.empty()) job.take.clear();
      fail(job, r.error);
      status.set_state("idle", "waiting for the button");
      return job;
    }
    std::fprintf(stderr, "faceboothd: %s recorded: %lld frames at %.2f fps (%lld filled, %lld tracked live)\n",
                 job.id.c_str(), static_cast<long long>(r.frames), r.fps, static_cast<long long>(r.filled),
                 static_cast<long long>(r.tracked_live));
    try {
      r.track.save(job.track);
    } catch (const std::exception& e) {
      job.track.clear();  // replay then tracks the take from the file
      std::fprintf(stderr, "faceboothd: warning: %s\n", e.what());
    }
    job.state = Job::State::Recorded;
    save_job_or_warn(job);
    process(job, r.take_end_us, stream.get());
    return job;
  }

  // Leftovers of a crash: AtomicFile/VideoWriter temporaries (".<name>.tmp-…")
  // of takes, tracks, results, job records and the status file.
  void remove_temporaries() {
    const fs::path state(cfg.state_dir);
    for (const fs::path& dir : {fs::path(cfg.output_dir), state / "takes", state / "jobs", state}) {
      std::error_code ec;
      for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string n = e.path().filename().string();
        const bool ours = n.rfind(".take-", 0) == 0 || (dir == state && n.rfind(".status.tmp-", 0) == 0);
        if (ours && n.find(".tmp-") != std::string::npos) fs::remove_all(e.path(), ec);
        if (n.rfind("take-", 0) == 0 && (n.ends_with(".video.mp4") || n.ends_with(".wav"))) fs::remove(e.path(), ec);
      }
    }
  }

  // A record read back from disk is not trusted to name files: the take,
  // track and output paths are the daemon's own, made from the id (which
  // load_job checked is a safe name and the record's file name), and the
  // target and a painted mask must be the configured ones. Returns why the
  // job cannot be finished, or "".
  std::string own_paths(Job& job) const {
    const fs::path takes = fs::path(cfg.state_dir) / "takes";
    const std::string take = (takes / (job.id + ".mp4")).string();
    const std::string track = job.track.empty() ? "" : (takes / (job.id + ".track.json")).string();
    const std::string output = (fs::path(cfg.output_dir) / (job.id + ".mp4")).string();
    for (auto [field, mine] : {std::pair{&job.take, &take}, std::pair{&job.track, &track}, std::pair{&job.output, &output}}) {
      if (*field != *mine) {
        std::fprintf(stderr, "faceboothd: %s: the record names %s; using %s\n", job.id.c_str(), field->c_str(),
                     mine->c_str());
        *field = *mine;
      }
    }
    if (std::find(cfg.targets.begin(), cfg.targets.end(), job.target) == cfg.targets.end()) {
      return "target '" + job.target + "' is not one of targets.folders";
    }
    const bool region = job.mask == "face" || job.mask == "eyes" || job.mask == "eyes-nose" || job.mask == "mouth";
    if (!region && job.mask != cfg.mask) return "mask '" + job.mask + "' is neither a region nor replay.mask";
    return {};
  }

  void recover() {
    const TrimAfterTake trim;
    remove_temporaries();
    for (Job& job : unfinished(cfg.state_dir)) {
      if (job.state == Job::State::Recording) {
        std::fprintf(stderr, "faceboothd: %s was interrupted while recording; the take is lost\n", job.id.c_str());
        fail(job, "interrupted during recording (daemon stopped or power lost)");
        continue;
      }
      const std::string foreign = own_paths(job);
      if (!foreign.empty()) {
        fail(job, foreign);
        continue;
      }
      std::fprintf(stderr, "faceboothd: finishing %s (%s when the daemon stopped)\n", job.id.c_str(),
                   to_string(job.state));
      process(job, 0);
    }
  }
};

Daemon::Daemon(Config config) {
  limit_malloc_arenas();  // before the Impl's threads and allocations
  impl_ = std::make_unique<Impl>(std::move(config));
}
Daemon::~Daemon() = default;

void Daemon::wake() { impl_->trigger->stop(); }

void Daemon::process(Job& job, int64_t take_end_us) { impl_->process(job, take_end_us); }

Job Daemon::take_now() {
  TriggerEvent press;
  press.time_us = steady_now_us();
  return impl_->take(press);
}

int Daemon::run(const std::atomic<bool>& stop) {
  Impl& d = *impl_;
  d.recover();
  d.run_purge();  // a deletion a crash interrupted is finished before the booth serves again
  d.status.set_state("idle", "waiting for the button");
  sd_notify(0, "READY=1");
  int64_t idle_since = 0;  // presses while starting up are honoured (a visitor pressed early)
  while (!stop.load()) {
    d.watchdog.alive();
    if (d.purge_now.exchange(false) || steady_now_us() >= d.next_purge_us) d.run_purge();
    std::optional<TriggerEvent> ev;
    try {
      ev = d.trigger->wait(std::chrono::milliseconds(200));
    } catch (const std::exception& e) {
      d.status.error(e.what());
      d.status.set_state("error", e.what());
      return 1;  // a broken trigger: nothing to carry on with; systemd restarts us
    }
    if (stop.load()) break;
    if (!ev || ev->kind != TriggerEvent::Kind::Press) continue;
    if (ev->time_us < idle_since) continue;  // pressed while busy: not a request for the next take
    if (d.purge_now.exchange(false)) d.run_purge();  // a visitor's deletion comes before the next take
    try {
      d.take(*ev);
    } catch (const std::exception& e) {  // take() reports its own failures; this is the last resort
      d.status.error(e.what());
      d.status.set_state("error", e.what());
      d.set_led(StatusLed::Mode::Off);
      d.status.set_state("idle", "waiting for the button");
    }
    idle_since = steady_now_us();
  }
  sd_notify(0, "STOPPING=1");
  d.status.set_state("stopped", "");
  return 0;
}

}  // namespace facebooth::daemon
