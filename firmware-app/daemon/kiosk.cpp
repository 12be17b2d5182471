// faceboothd's kiosk screen: preview thread, page presses, targets and the /kiosk routes (kiosk.h).
#include "firmware-app/daemon/kiosk.h"

#include <httplib.h>
#include <sys/resource.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/clock.h"
#include "firmware-app/daemon/composite_preview.h"
#include "firmware-app/daemon/job.h"
#include "firmware-app/daemon/names.h"
#include "firmware-app/daemon/retention.h"
#include "firmware-app/daemon/share.h"
#include "pipeline/common/error.h"
#include "pipeline/common/paths.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"
#include "pipeline/track/track.h"

namespace facebooth::daemon {

namespace fs = std::filesystem;

std::string face_hint(const Landmarks68* face, int width) {
  if (!face || width <= 0) return "none";
  float x0 = face->pt[0].x, x1 = face->pt[0].x;
  for (const auto& p : face->pt) {
    x0 = std::min(x0, p.x);
    x1 = std::max(x1, p.x);
  }
  if (x1 - x0 < 0.18f * static_cast<float>(width)) return "closer";
  // Outer eye corners 36 and 45, nose tip 30 (iBUG 68).
  const cv::Point2f l = face->pt[36], r = face->pt[45], nose = face->pt[30];
  const float eyes = std::hypot(r.x - l.x, r.y - l.y);
  if (eyes <= 1) return "none";
  const cv::Point2f mid = (l + r) * 0.5f;
  const cv::Point2f axis = (r - l) / eyes;
  const float off = (nose - mid).dot(axis);  // along the eye line: a turned head
  if (std::abs(off) > 0.25f * eyes) return "turn";
  return "ok";
}

bool kiosk_stream_path(const std::string& path) {
  return path == "/kiosk/preview.mjpg" || path == "/kiosk/composite.mjpg";
}

// ---------------------------------------------------------------- trigger

KioskTrigger::KioskTrigger(std::unique_ptr<Trigger> inner) : inner_(std::move(inner)) {}

void KioskTrigger::press() {
  {
    std::lock_guard lock(mu_);
    TriggerEvent e;
    e.kind = TriggerEvent::Kind::Press;
    e.time_us = steady_now_us();
    presses_.push_back(e);
  }
  cv_.notify_all();
}

void KioskTrigger::stop() {
  {
    std::lock_guard lock(mu_);
    stopped_ = true;
  }
  cv_.notify_all();
  inner_->stop();
}

std::optional<TriggerEvent> KioskTrigger::wait(std::chrono::microseconds timeout) {
  // The configured trigger is asked in slices of ≤ 50 ms, the page's presses in between.
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    {
      std::lock_guard lock(mu_);
      if (stopped_) return std::nullopt;
      if (!presses_.empty()) {
        const TriggerEvent e = presses_.front();
        presses_.erase(presses_.begin());
        return e;
      }
    }
    const auto left = std::chrono::duration_cast<std::chrono::microseconds>(deadline - std::chrono::steady_clock::now());
    const auto slice = std::clamp(left, std::chrono::microseconds(0), std::chrono::microseconds(50000));
    if (auto e = inner_->wait(slice)) return e;
    if (left <= std::chrono::microseconds(0)) return std::nullopt;
  }
}

// ---------------------------------------------------------------- kiosk

namespace {

constexpr int64_t kWatchUs = 5'000'000;      // a /kiosk request this recent: someone watches
constexpr int64_t kDetectEveryUs = 200'000;  // idle face finding, ≤ 5 a second
constexpr int64_t kRetryUs = 2'000'000;      // a failed camera is tried again
constexpr int kMaxStreams = 8;  // camera and composite streams together (each holds a server worker)
constexpr int64_t kRecordingFrameUs = 50'000;  // recording: ≤ 20 preview frames a second
constexpr uint64_t kLowDiskBytes = 200ull * 1024 * 1024;
constexpr int64_t kIdleLostResetFrames = 60;      // idle: 2 s without a face, the tracker starts afresh
constexpr int64_t kCompositeForgetUs = 60'000'000;  // the composite's target let go after this long unwatched
constexpr int kCompositeNice = 5;                  // the composite thread yields to the recorder and tracker

// The newest tracked frame waiting for the composite thread.
struct CompositeOffer {
  cv::Mat image;
  FaceState state;
  Eigen::VectorXf identity;
  int64_t index = 0;
  int64_t visitor = 0;  // which tracking run of the kiosk's: a new one is a new visitor (their parse model)
};

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return {};
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string jpeg(const cv::Mat& img, int quality) {
  std::vector<uchar> buf;
  cv::imencode(".jpg", img, buf, {cv::IMWRITE_JPEG_QUALITY, quality});
  return std::string(buf.begin(), buf.end());
}

struct TargetInfo {
  std::string path, name;
  std::string thumb;     // JPEG; empty: none
  double length_s = 0;   // the clip's duration
};

TargetInfo describe_target(const std::string& dir) {
  TargetInfo t;
  t.path = dir;
  t.name = fs::path(dir).filename().string();
  if (t.name.empty()) t.name = fs::path(dir).parent_path().filename().string();
  try {
    const Track track = Track::load((fs::path(dir) / "target.json").string());
    const double fps = track.fps > 0 ? track.fps : 30;
    t.length_s = static_cast<double>(track.frames.size()) / fps;
    const std::string copy = prepared_clip_path(dir, track.video);
    VideoReader reader(fs::exists(copy) ? copy : track.video);
    Frame f;
    if (reader.read(f) && !f.image.empty()) {
      cv::Mat small;
      const double s = 160.0 / f.image.cols;
      cv::resize(f.image, small, cv::Size(), s, s, cv::INTER_AREA);
      t.thumb = jpeg(small, 85);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "faceboothd: kiosk: no thumbnail for %s (%s)\n", dir.c_str(), e.what());
  }
  return t;
}

}  // namespace

struct Kiosk::Impl {
  Camera& camera;
  KioskTrigger& trigger;
  LandmarkDetector detector;
  std::function<std::string()> status_json, last_result;
  const FaceModel* model = nullptr;  // null: no composite preview
  KioskHooks hooks;
  Privacy privacy;
  bool share_configured = false;
  std::string mask;
  bool parse = true;  // replay.parse: the composite uses the face parse
  std::string output_dir, state_dir;
  double configured_length_s = 0;
  std::string page, page_problem;
  std::vector<TargetInfo> targets;

  mutable std::mutex mu;
  std::condition_variable cv;       // new offered frame, new JPEG, pause/resume, quit
  size_t active = 0;
  bool quit = false, paused = false, camera_running = false;
  cv::Mat offered;
  int64_t offered_seq = 0, processed_seq = 0;
  std::optional<Landmarks68> tracked_face;  // recording: the tracker's
  std::optional<Landmarks68> found_face;    // idle: found here
  std::string hint = "none";
  std::string camera_error;
  std::shared_ptr<const std::string> frame_jpeg;
  int64_t jpeg_seq = 0, frames = 0;
  int64_t take_frames = 0, take_face_frames = 0;
  std::string report_for;  // last_result the cached report is of
  nlohmann::json report;
  std::atomic<int64_t> last_viewer_us{0};
  std::atomic<int> streams{0};
  std::atomic<int> all_streams{0};  // camera + composite (kMaxStreams)
  int64_t last_offer_us = 0;  // the recording thread's own
  int64_t recorded_frames = 0;
  // The composite preview (kiosk.h).
  std::atomic<int64_t> last_composite_viewer_us{-kWatchUs};
  std::atomic<int> composite_streams{0};
  std::optional<CompositeOffer> composite_offer;  // under mu
  std::shared_ptr<const std::string> composite_jpeg;
  int64_t composite_seq = 0;
  std::string composite_target, composite_error;
  CompositeTiming composite_timing;
  double composite_jpeg_ms = 0;
  // The idle tracker (the kiosk thread's own).
  std::optional<OnlineTracker> idle_tracker;
  int64_t idle_index = 0, idle_lost = 0;
  // Each fresh idle tracker (the camera started, or 2 s without a face) is a
  // new visitor; a take's frames are the visitor's who was in front of it. Under mu.
  int64_t visitor = 0;
  std::thread thread, composite_thread;

  Impl(const Config& cfg, Camera& cam, KioskTrigger& trig, const LandmarkDetector& det,
       std::function<std::string()> status, std::function<std::string()> result, const FaceModel* face_model,
       KioskHooks h)
      : camera(cam),
        trigger(trig),
        detector(det.clone()),
        status_json(std::move(status)),
        last_result(std::move(result)),
        model(face_model),
        hooks(std::move(h)),
        privacy(cfg.privacy),
        share_configured(cfg.share.enabled),
        mask(cfg.mask),
        parse(cfg.parse),
        output_dir(cfg.output_dir),
        state_dir(cfg.state_dir),
        configured_length_s(cfg.take_length_s) {
    try {
      const std::string p = find_data_file("kiosk/index.html");
      page = read_file(p);
      if (page.empty()) page_problem = p + ": empty or unreadable";
    } catch (const std::exception& e) {
      page_problem = e.what();
    }
    if (!page_problem.empty()) std::fprintf(stderr, "faceboothd: kiosk page: %s\n", page_problem.c_str());
    for (const auto& t : cfg.targets) {
      targets.push_back(describe_target(t));
      if (t == cfg.active_target) active = targets.size() - 1;
    }
    thread = std::thread([this] { run(); });
    if (model) composite_thread = std::thread([this] { composite_run(); });
  }

  ~Impl() {
    {
      std::lock_guard lock(mu);
      quit = true;
    }
    cv.notify_all();
    thread.join();
    if (composite_thread.joinable()) composite_thread.join();
  }

  bool watched() const { return steady_now_us() - last_viewer_us.load() < kWatchUs; }
  bool composite_watched() const {
    return model && steady_now_us() - last_composite_viewer_us.load() < kWatchUs;
  }

  // Any thread: the newest tracked frame for the composite (an older one still waiting is dropped).
  void offer_composite(const cv::Mat& image, const FaceState& state, const Eigen::VectorXf& identity, int64_t index) {
    if (!composite_watched()) return;
    {
      std::lock_guard lock(mu);
      composite_offer = CompositeOffer{image, state, identity, index, visitor};
    }
    cv.notify_all();
  }

  // The composite thread: newest offer → composite → JPEG (kiosk.h).
  void composite_run() {
    // Linux: a thread's nice value is its own (setpriority on its tid).
    if (::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), kCompositeNice) != 0)
      std::fprintf(stderr, "faceboothd: kiosk: composite thread keeps the default priority\n");
    std::unique_ptr<CompositePreview> preview;
    int64_t preview_visitor = -1;
    int64_t unwatched_since = steady_now_us();
    std::unique_lock lock(mu);
    while (!quit) {
      cv.wait_for(lock, std::chrono::milliseconds(200), [&] { return quit || composite_offer.has_value(); });
      if (quit) break;
      if (!composite_offer) {
        if (composite_watched()) unwatched_since = steady_now_us();
        if (preview && steady_now_us() - unwatched_since > kCompositeForgetUs) {
          lock.unlock();
          preview.reset();  // ~140 MB of target frames
          lock.lock();
          composite_target.clear();
        }
        continue;
      }
      unwatched_since = steady_now_us();
      CompositeOffer o = std::move(*composite_offer);
      composite_offer.reset();
      const std::string want = targets.empty() ? std::string() : targets[active].path;
      lock.unlock();
      std::string error;
      std::shared_ptr<const std::string> encoded;
      CompositeTiming timing;
      double jpeg_ms = 0;
      try {
        if (!preview) preview = std::make_unique<CompositePreview>(*model, mask, parse);
        if (preview->target() != want) preview->set_target(want);
        if (o.visitor != preview_visitor) preview->forget_visitor();
        preview_visitor = o.visitor;
        const cv::Mat out = preview->compose(o.image, o.state, o.identity, o.index, &timing);
        const auto t0 = std::chrono::steady_clock::now();
        encoded = std::make_shared<const std::string>(jpeg(out, 75));
        jpeg_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      } catch (const std::exception& e) {
        error = e.what();
        preview.reset();
      }
      lock.lock();
      if (!error.empty()) {
        if (composite_error != error) std::fprintf(stderr, "faceboothd: kiosk: composite preview: %s\n", error.c_str());
        composite_error = error;
        // An offer made while the target would not load is not retried at once.
        lock.unlock();
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        lock.lock();
        continue;
      }
      composite_error.clear();
      composite_target = want;
      composite_jpeg = std::move(encoded);
      ++composite_seq;
      composite_timing.align_ms += timing.align_ms;
      composite_timing.colour_ms += timing.colour_ms;
      composite_timing.blend_ms += timing.blend_ms;
      composite_timing.parse_ms += timing.parse_ms;
      composite_timing.composited += timing.composited;
      composite_timing.passed_through += timing.passed_through;
      composite_jpeg_ms += jpeg_ms;
      cv.notify_all();
    }
  }

  // Idle, the kiosk's thread, while the composite is watched: the camera frame
  // tracked (the composite's source and the hint's face; kiosk.h).
  std::optional<Landmarks68> track_idle(const cv::Mat& img) {
    if (!idle_tracker) {
      idle_tracker.emplace(*model, detector.clone());
      idle_index = idle_lost = 0;
      std::lock_guard lock(mu);
      ++visitor;
    }
    Frame f;
    f.image = img;
    f.index = idle_index;
    f.pts_us = idle_index * 33'333;
    std::optional<Landmarks68> face;
    try {
      const FaceState& s = idle_tracker->push(f);
      offer_composite(img, s, idle_tracker->identity(), idle_index);
      if (s.tracked) face = s.landmarks;
      idle_lost = s.tracked ? 0 : idle_lost + 1;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "faceboothd: kiosk: idle tracking: %s\n", e.what());
      idle_lost = kIdleLostResetFrames;
    }
    ++idle_index;
    if (idle_lost >= kIdleLostResetFrames) idle_tracker.reset();
    return face;
  }

  // The preview frame: the face drawn, JPEG-encoded for the streams.
  void publish(const cv::Mat& img, bool detect, int64_t& last_detect_us) {
    std::optional<Landmarks68> face;
    if (detect && composite_watched()) {
      const std::optional<Landmarks68> found = track_idle(img);
      std::lock_guard lock(mu);
      found_face = found;
    } else if (detect && steady_now_us() - last_detect_us >= kDetectEveryUs) {
      last_detect_us = steady_now_us();
      // HOG finds faces from 80 px: on a frame scaled to 320 px on its short
      // side that is a face a quarter of the frame high (640x480: 120 px),
      // about where "step closer" begins; smaller frames are searched as they are.
      const double scale = std::min(1.0, 320.0 / std::min(img.cols, img.rows));
      cv::Mat small = img;
      if (scale < 1) cv::resize(img, small, cv::Size(), scale, scale, cv::INTER_AREA);
      std::optional<Landmarks68> found;
      try {
        const auto boxes = detector.detect_faces(small);
        if (!boxes.empty()) {
          const auto big = *std::max_element(boxes.begin(), boxes.end(),
                                             [](const cv::Rect2f& a, const cv::Rect2f& b) { return a.area() < b.area(); });
          const float k = static_cast<float>(1 / scale);
          found = detector.fit(img, cv::Rect2f(big.x * k, big.y * k, big.width * k, big.height * k));
        }
      } catch (const std::exception&) {
        found.reset();
      }
      std::lock_guard lock(mu);
      found_face = found;
    }
    {
      std::lock_guard lock(mu);
      face = detect ? found_face : tracked_face;
    }
    const std::string h = face_hint(face ? &*face : nullptr, img.cols);
    cv::Mat shown = img.clone();
    if (face) {
      const cv::Scalar colour = h == "ok" ? cv::Scalar(80, 220, 80) : cv::Scalar(0, 170, 255);
      cv::rectangle(shown, box_from_landmarks(*face), colour, 2);
      for (const auto& p : face->pt) cv::circle(shown, p, 2, colour, cv::FILLED);
    }
    auto encoded = std::make_shared<const std::string>(jpeg(shown, 75));
    {
      std::lock_guard lock(mu);
      hint = h;
      frame_jpeg = std::move(encoded);
      ++jpeg_seq;
      ++frames;
    }
    cv.notify_all();
  }

  void stop_camera_locked() {
    camera.stop();
    camera_running = false;
    cv.notify_all();
  }

  void run() {
    int64_t retry_at = 0, last_detect_us = 0;
    std::unique_lock lock(mu);
    while (!quit) {
      const bool own = watched() && !paused;
      if (!own && camera_running) stop_camera_locked();
      if (own && !camera_running && steady_now_us() >= retry_at) {
        try {
          camera.start();
          camera_running = true;
          idle_tracker.reset();  // frames from before are not this run's
        } catch (const std::exception& e) {
          camera_error = e.what();
          retry_at = steady_now_us() + kRetryUs;
        }
      }
      if (camera_running) {
        lock.unlock();
        CameraResult r = camera.next(std::chrono::milliseconds(50));
        if (r.status == CameraResult::Status::Frame) {
          publish(r.frame.image, true, last_detect_us);
          lock.lock();
          camera_error.clear();
          continue;
        }
        lock.lock();
        if (r.status == CameraResult::Status::Error) {
          camera_error = r.message;
          stop_camera_locked();
          retry_at = steady_now_us() + kRetryUs;
        } else if (r.status == CameraResult::Status::EndOfStream) {
          stop_camera_locked();  // a file camera: plays again
          retry_at = steady_now_us() + 500'000;
        }
        continue;
      }
      cv.wait_for(lock, std::chrono::milliseconds(100), [&] { return quit || offered_seq != processed_seq; });
      if (quit) break;
      if (offered_seq != processed_seq) {  // recording: the recorder's newest frame
        processed_seq = offered_seq;
        const cv::Mat img = offered;
        lock.unlock();
        publish(img, false, last_detect_us);
        lock.lock();
      }
    }
    if (camera_running) stop_camera_locked();
  }

  nlohmann::json state_json() {
    nlohmann::json j;
    try {
      j["status"] = nlohmann::json::parse(status_json());
    } catch (const std::exception&) {
      j["status"] = nullptr;
    }
    const std::string result = last_result();
    {
      std::lock_guard lock(mu);
      j["preview"] = {{"frames", frames}, {"face", hint != "none"}, {"hint", hint}, {"camera_error", camera_error},
                      {"tracked_frames", take_frames}, {"recorded_frames", recorded_frames}};
      const double n = static_cast<double>(std::max<int64_t>(1, composite_timing.composited));
      j["preview"]["composite"] = {
          {"available", model != nullptr},
          {"frames", composite_seq},
          {"composited", composite_timing.composited},
          {"passed_through", composite_timing.passed_through},
          {"target", composite_target},
          {"error", composite_error},
          {"ms",
           {{"align", composite_timing.align_ms / n},
            {"colour", composite_timing.colour_ms / n},
            {"blend", composite_timing.blend_ms / n},
            {"parse", composite_timing.parse_ms / n},
            {"jpeg", composite_jpeg_ms / static_cast<double>(std::max<int64_t>(1, composite_seq))}}}};
      nlohmann::json ts = nlohmann::json::array();
      for (size_t i = 0; i < targets.size(); ++i)
        ts.push_back({{"index", i}, {"name", targets[i].name}, {"active", i == active}, {"thumbnail", !targets[i].thumb.empty()}});
      j["targets"] = ts;
      if (result.empty()) {  // none yet, or deleted
        report_for.clear();
        report = nullptr;
      } else if (result != report_for) {
        // The job record of the last result: its id is the result's stem (daemon.cpp).
        report_for = result;
        report = nullptr;
        try {
          const Job job = load_job(job_path(state_dir, fs::path(result).stem().string()));
          report = {{"take", job.id}, {"result", result}, {"quality", job.quality}, {"frames", job.frames}};
          if (take_frames > 0)
            report["face_fraction"] = static_cast<double>(take_face_frames) / static_cast<double>(take_frames);
        } catch (const std::exception& e) {
          report = {{"take", fs::path(result).stem().string()}, {"result", result}, {"error", e.what()}};
        }
      }
      // The report is written a moment after the result: read it again until it is there.
      if (!report.is_null() && report.contains("quality") && report["quality"].is_null()) report_for.clear();
      j["report"] = report;
    }
    j["privacy"] = {{"keep_takes_h", std::isfinite(privacy.keep_takes_h) ? nlohmann::json(privacy.keep_takes_h) : nullptr},
                    {"keep_results_h",
                     std::isfinite(privacy.keep_results_h) ? nlohmann::json(privacy.keep_results_h) : nullptr}};
    j["share"] = {{"available", share_configured && hooks.share != nullptr}};
    struct statvfs fsinfo {};
    if (::statvfs(output_dir.c_str(), &fsinfo) == 0) {
      const uint64_t free_bytes = static_cast<uint64_t>(fsinfo.f_bavail) * fsinfo.f_frsize;
      j["disk"] = {{"free_bytes", free_bytes}, {"low", free_bytes < kLowDiskBytes}};
    } else {
      j["disk"] = {{"free_bytes", nullptr}, {"low", false}};
    }
    return j;
  }

  // The camera preview's stream, or with `composite` the composite's.
  void stream(httplib::Response& res, bool composite) {
    std::atomic<int>& open = composite ? composite_streams : streams;
    if (composite && !model) {
      res.status = 503;
      res.set_content("no composite preview (no face model)\n", "text/plain");
      return;
    }
    if (++all_streams > kMaxStreams) {
      --all_streams;
      res.status = 503;
      res.set_content("too many preview streams\n", "text/plain");
      return;
    }
    ++open;
    auto sent = std::make_shared<int64_t>(0);
    res.set_header("Cache-Control", "no-store");
    res.set_chunked_content_provider(
        "multipart/x-mixed-replace; boundary=fbframe",
        [this, sent, composite](size_t, httplib::DataSink& sink) {
          last_viewer_us = steady_now_us();  // an open stream is someone watching
          if (composite) last_composite_viewer_us = steady_now_us();
          const int64_t& seq = composite ? composite_seq : jpeg_seq;
          const std::shared_ptr<const std::string>& latest = composite ? composite_jpeg : frame_jpeg;
          std::shared_ptr<const std::string> img;
          {
            std::unique_lock lock(mu);
            cv.wait_for(lock, std::chrono::milliseconds(500), [&] { return quit || seq != *sent; });
            if (quit) return false;
            if (seq == *sent || !latest) return true;  // nothing new: ask again
            *sent = seq;
            img = latest;
          }
          // One part, one write (one HTTP chunk).
          std::string part = "--fbframe\r\nContent-Type: image/jpeg\r\nContent-Length: " +
                             std::to_string(img->size()) + "\r\n\r\n";
          part.reserve(part.size() + img->size() + 2);
          part += *img;
          part += "\r\n";
          return sink.write(part.data(), part.size());
        },
        [this, &open](bool) {
          --open;
          --all_streams;
        });
  }

  bool post_allowed(const httplib::Request& req, httplib::Response& res) {
    if (req.method != "POST") {
      res.status = 405;
      res.set_header("Allow", "POST");
      res.set_content("only POST\n", "text/plain");
      return false;
    }
    if (req.get_header_value("X-Facebooth") != "1") {
      res.status = 403;
      res.set_content("the kiosk page's requests carry X-Facebooth: 1\n", "text/plain");
      return false;
    }
    return true;
  }

  bool handle(const httplib::Request& req, httplib::Response& res) {
    const std::string& p = req.path;
    if (p != "/kiosk" && p.rfind("/kiosk/", 0) != 0) return false;
    last_viewer_us = steady_now_us();
    const bool get = req.method == "GET" || req.method == "HEAD";
    const auto only_get = [&] {
      res.status = 405;
      res.set_header("Allow", "GET, HEAD");
      res.set_content("only GET and HEAD\n", "text/plain");
    };
    if (p == "/kiosk" || p == "/kiosk/") {
      if (!get) return only_get(), true;
      if (!page_problem.empty()) {
        res.status = 404;
        res.set_content("kiosk page not installed: " + page_problem + "\n", "text/plain");
      } else {
        res.status = 200;
        res.set_content(page, "text/html; charset=utf-8");
      }
    } else if (p == "/kiosk/state") {
      if (!get) return only_get(), true;
      res.status = 200;
      res.set_content(state_json().dump() + "\n", "application/json");
    } else if (p == "/kiosk/preview.mjpg") {
      if (!get) return only_get(), true;
      stream(res, false);
    } else if (p == "/kiosk/composite.mjpg") {
      if (!get) return only_get(), true;
      last_composite_viewer_us = steady_now_us();
      stream(res, true);
    } else if (p == "/kiosk/preview.jpg" || p == "/kiosk/composite.jpg") {
      if (!get) return only_get(), true;
      const bool composite = p == "/kiosk/composite.jpg";
      if (composite) last_composite_viewer_us = steady_now_us();
      std::shared_ptr<const std::string> img;
      {
        std::lock_guard lock(mu);
        img = composite ? composite_jpeg : frame_jpeg;
      }
      if (!img) {
        res.status = 503;
        res.set_content("no preview frame yet\n", "text/plain");
      } else {
        res.status = 200;
        res.set_content(*img, "image/jpeg");
      }
    } else if (p.rfind("/kiosk/thumb/", 0) == 0 && p.ends_with(".jpg")) {
      if (!get) return only_get(), true;
      const std::string n = p.substr(13, p.size() - 13 - 4);
      const bool digits = !n.empty() && n.size() < 4 && std::all_of(n.begin(), n.end(), [](char c) { return c >= '0' && c <= '9'; });
      const size_t i = digits ? std::stoul(n) : targets.size();
      if (i >= targets.size() || targets[i].thumb.empty()) {
        res.status = 404;
        res.set_content("no such thumbnail\n", "text/plain");
      } else {
        res.status = 200;
        res.set_content(targets[i].thumb, "image/jpeg");
      }
    } else if (p == "/kiosk/result.mp4") {
      if (!get) return only_get(), true;
      const std::string result = shown_result();
      std::string bytes = result.empty() ? std::string() : read_file(result);
      if (bytes.empty()) {
        res.status = 404;
        res.set_content("no result yet\n", "text/plain");
      } else {
        res.set_content(std::move(bytes), "video/mp4");  // status left to httplib: 200, or 206 for a Range
      }
    } else if (p == "/kiosk/press") {
      if (!post_allowed(req, res)) return true;
      trigger.press();
      res.status = 202;
      res.set_content("{\"pressed\": true}\n", "application/json");
    } else if (p == "/kiosk/target") {
      if (!post_allowed(req, res)) return true;
      const std::string n = req.get_param_value("i");
      const bool digits = !n.empty() && n.size() < 4 && std::all_of(n.begin(), n.end(), [](char c) { return c >= '0' && c <= '9'; });
      const size_t i = digits ? std::stoul(n) : targets.size();
      if (i >= targets.size()) {
        res.status = 400;
        res.set_content("no such target\n", "text/plain");
      } else {
        {
          std::lock_guard lock(mu);
          active = i;
        }
        std::fprintf(stderr, "faceboothd: kiosk: active target %s\n", targets[i].path.c_str());
        res.status = 200;
        res.set_content("{\"active\": " + std::to_string(i) + "}\n", "application/json");
      }
    } else if (p == "/kiosk/delete") {
      if (!post_allowed(req, res)) return true;
      const std::string id = req.get_param_value("take");
      if (!on_screen(id) || !hooks.delete_take) {
        res.status = 404;
        res.set_content("no such video on the screen\n", "text/plain");
        return true;
      }
      try {
        hooks.delete_take(id);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "faceboothd: kiosk: %s: cannot delete (%s)\n", id.c_str(), e.what());
        res.status = 500;
        res.set_content("the video could not be deleted\n", "text/plain");
        return true;
      }
      if (hooks.share) hooks.share->revoke(id);  // its link dies now, not at the purge
      std::fprintf(stderr, "faceboothd: kiosk: %s: the visitor asked for their video to be deleted\n", id.c_str());
      res.status = 202;
      res.set_content(nlohmann::json({{"deleting", id}}).dump() + "\n", "application/json");
    } else if (p == "/kiosk/share") {
      if (!post_allowed(req, res)) return true;
      const std::string id = req.get_param_value("take");
      if (!on_screen(id)) {
        res.status = 404;
        res.set_content("no such video on the screen\n", "text/plain");
        return true;
      }
      if (!hooks.share) {
        res.status = 503;
        res.set_content(nlohmann::json({{"error", "no share listener ([share] listen)"}}).dump() + "\n", "application/json");
        return true;
      }
      try {
        const ShareLinks::Offer o = hooks.share->link_for(id, last_result());
        res.status = 200;
        res.set_content(nlohmann::json({{"url", o.url}, {"expires_in_s", o.expires_in_s}, {"downloads_left", o.downloads_left}})
                                .dump() + "\n",
                        "application/json");
      } catch (const std::exception& e) {
        res.status = 503;
        res.set_content(nlohmann::json({{"error", e.what()}}).dump() + "\n", "application/json");
      }
    } else if (p == "/kiosk/share.png") {
      if (!get) return only_get(), true;
      const std::string id = req.get_param_value("take");
      std::optional<ShareLinks::Offer> o;
      if (hooks.share && on_screen(id)) o = hooks.share->live(id);
      if (!o) {
        res.status = 404;
        res.set_content("no live link\n", "text/plain");
        return true;
      }
      res.status = 200;
      res.set_content(qr_png(o->url), "image/png");
    } else {
      res.status = 404;
      res.set_content("not found\n", "text/plain");
    }
    return true;
  }

  // The result on the screen, unless its visitor asked for it to be deleted.
  std::string shown_result() {
    const std::string result = last_result();
    if (result.empty()) return result;
    try {
      if (deletion_requested(state_dir, fs::path(result).stem().string())) return {};
    } catch (const std::exception&) {
      return {};
    }
    return result;
  }

  // `id` names the take whose result is on the screen (status last_result).
  bool on_screen(const std::string& id) {
    if (!is_safe_name(id)) return false;
    const std::string result = shown_result();
    return !result.empty() && fs::path(result).stem().string() == id;
  }
};

Kiosk::Kiosk(const Config& cfg, Camera& camera, KioskTrigger& trigger, const LandmarkDetector& detector,
             std::function<std::string()> status_json, std::function<std::string()> last_result,
             const FaceModel* model, KioskHooks hooks)
    : impl_(std::make_unique<Impl>(cfg, camera, trigger, detector, std::move(status_json), std::move(last_result),
                                   model, std::move(hooks))) {}

void Kiosk::forget_visitor() {
  std::lock_guard lock(impl_->mu);
  impl_->frame_jpeg.reset();
  impl_->composite_jpeg.reset();
  impl_->composite_offer.reset();
  impl_->offered = cv::Mat();
  impl_->tracked_face.reset();
  impl_->found_face.reset();
  impl_->report = nullptr;
  impl_->report_for.clear();
}

Kiosk::~Kiosk() = default;

bool Kiosk::handle(const httplib::Request& req, httplib::Response& res) { return impl_->handle(req, res); }

void Kiosk::pause_camera() {
  std::unique_lock lock(impl_->mu);
  impl_->paused = true;
  impl_->cv.notify_all();
  impl_->cv.wait(lock, [&] { return !impl_->camera_running; });
}

void Kiosk::resume_camera() {
  {
    std::lock_guard lock(impl_->mu);
    impl_->paused = false;
    impl_->tracked_face.reset();
  }
  impl_->cv.notify_all();
}

void Kiosk::tracked_frame(const Frame& frame, const FaceState& state, const Eigen::VectorXf& identity) {
  impl_->offer_composite(frame.image, state, identity, frame.index);
}

void Kiosk::frame(const cv::Mat& bgr) {
  {
    std::lock_guard lock(impl_->mu);
    ++impl_->recorded_frames;
  }
  if (!impl_->watched()) return;
  // ≤ 20 previews a second while recording: the recorder and the tracker need the cores more.
  const int64_t now = steady_now_us();
  if (now - impl_->last_offer_us < kRecordingFrameUs) return;
  impl_->last_offer_us = now;
  {
    std::lock_guard lock(impl_->mu);
    impl_->offered = bgr;  // shared, never written: the recorder's frame
    ++impl_->offered_seq;
  }
  impl_->cv.notify_all();
}

void Kiosk::tracked(const Landmarks68* face) {
  std::lock_guard lock(impl_->mu);
  ++impl_->take_frames;
  if (face) {
    ++impl_->take_face_frames;
    impl_->tracked_face = *face;
  } else {
    impl_->tracked_face.reset();
  }
}

void Kiosk::take_started() {
  std::lock_guard lock(impl_->mu);
  impl_->take_frames = impl_->take_face_frames = 0;
  impl_->recorded_frames = 0;
  impl_->tracked_face.reset();
}

std::string Kiosk::active_target() const {
  std::lock_guard lock(impl_->mu);
  return impl_->targets[impl_->active].path;
}

double Kiosk::take_length_s() const {
  if (impl_->configured_length_s > 0) return impl_->configured_length_s;
  std::lock_guard lock(impl_->mu);
  return impl_->targets[impl_->active].length_s;
}

}  // namespace facebooth::daemon
