// faceboothd take: capture -> VideoWriter now, OnlineTracker on its own thread (recorder.h).
#include "firmware-app/daemon/recorder.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>

#include "capture/clock.h"
#include "firmware-app/daemon/audio_capture.h"
#include "pipeline/common/error.h"
#include "pipeline/media/media.h"

namespace facebooth::daemon {

namespace {

namespace fs = std::filesystem;

// The tracker thread: frames from a bounded queue while the take runs, then
// (if the queue ever overflowed) the rest from the finished take file.
class LiveTracker {
 public:
  LiveTracker(const FaceModel& model, const LandmarkDetector& detector, size_t capacity, double fps,
              std::function<void(const FaceState&)> on_tracked,
              std::function<void(const Frame&, const FaceState&, const Eigen::VectorXf&)> on_tracked_frame,
              TrackedTakeFrame on_tracked_take)
      : tracker_(model, detector.clone()),
        capacity_(capacity),
        fps_(fps),
        on_tracked_(std::move(on_tracked)),
        on_tracked_frame_(std::move(on_tracked_frame)),
        on_tracked_take_(std::move(on_tracked_take)),
        thread_([this] { run(); }) {}
  ~LiveTracker() {
    abort();
    if (thread_.joinable()) thread_.join();
  }

  // Recording thread: never blocks. False once live feeding has stopped.
  bool offer(const Frame& f) {
    std::lock_guard lock(mu_);
    if (overflowed_) return false;
    if (queue_.size() >= capacity_) {
      overflowed_ = true;
      catch_up_from_ = f.index;
      std::fprintf(stderr, "faceboothd: tracker %zu frames behind at frame %lld; it catches up from the take file\n",
                   queue_.size(), static_cast<long long>(f.index));
      return false;
    }
    queue_.push_back(f);
    cv_.notify_one();
    return true;
  }
  // The take file is complete (or empty: no catch-up possible).
  void finish(const std::string& take_file) {
    std::lock_guard lock(mu_);
    take_file_ = take_file;
    finished_ = true;
    cv_.notify_one();
  }
  void abort() {
    std::lock_guard lock(mu_);
    aborted_ = true;
    cv_.notify_one();
  }
  // After finish(): joins and returns the track, or throws the tracker's Error.
  Track result(int64_t* tracked_live) {
    thread_.join();
    if (!error_.empty()) throw Error(error_);
    *tracked_live = live_;
    return tracker_.track();
  }

 private:
  void push(Frame f) {
    f.pts_us = std::llround(static_cast<double>(pushed_) * 1e6 / fps_);  // the take file's clock
    f.index = pushed_++;
    const FaceState& s = tracker_.push(f);
    if (on_tracked_) on_tracked_(s);
    if (on_tracked_frame_) on_tracked_frame_(f, s, tracker_.identity());
    if (on_tracked_take_) on_tracked_take_(f, s, tracker_.identity(), tracker_.identity_offsets());
  }
  void run() {
    try {
      while (true) {
        Frame f;
        {
          std::unique_lock lock(mu_);
          cv_.wait(lock, [&] { return aborted_ || finished_ || !queue_.empty(); });
          if (aborted_) return;
          if (queue_.empty()) break;  // finished_ and drained
          f = std::move(queue_.front());
          queue_.pop_front();
        }
        push(std::move(f));
        ++live_;
      }
      std::string file;
      int64_t from = 0;
      {
        std::lock_guard lock(mu_);
        if (!overflowed_) return;
        file = take_file_;
        from = catch_up_from_;
      }
      if (file.empty()) return;
      VideoReader reader(file);
      Frame f;
      for (int64_t i = 0; reader.read(f); ++i) {
        if (i < from) continue;  // tracked live already
        {
          std::lock_guard lock(mu_);
          if (aborted_) return;
        }
        push(std::move(f));
      }
    } catch (const std::exception& e) {
      error_ = std::string("tracking: ") + e.what();
    }
  }

  OnlineTracker tracker_;
  const size_t capacity_;
  const double fps_;
  const std::function<void(const FaceState&)> on_tracked_;
  const std::function<void(const Frame&, const FaceState&, const Eigen::VectorXf&)> on_tracked_frame_;
  const TrackedTakeFrame on_tracked_take_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Frame> queue_;
  bool overflowed_ = false, finished_ = false, aborted_ = false;
  int64_t catch_up_from_ = 0;
  std::string take_file_;
  int64_t pushed_ = 0, live_ = 0;
  std::string error_;
  std::thread thread_;  // last: starts after every member above exists
};

}  // namespace

TakeResult record_take(Camera& camera, Trigger& trigger, const FaceModel& model, const LandmarkDetector& detector,
                       const TakeRequest& rq) {
  TakeResult r;
  try {
    camera.start();
  } catch (const std::exception& e) {
    r.error = std::string("camera failed: ") + e.what();
    return r;
  }
  const CameraFormat fmt = camera.format();
  r.fps = fmt.fps > 0 ? fmt.fps : 30;
  r.width = fmt.width & ~1;
  r.height = fmt.height & ~1;
  const int64_t length = std::max<int64_t>(1, std::llround(rq.length_s * r.fps));
  const bool with_audio = !rq.audio_capture.empty();
  const std::string video_path = with_audio ? rq.take_path + ".video.mp4" : rq.take_path;
  const std::string wav_path = rq.take_path + ".wav";

  std::optional<VideoWriter> writer;
  std::optional<AudioRecorder> audio;
  std::optional<LiveTracker> tracker;
  try {
    VideoWriterOptions vo;
    vo.fps = r.fps;
    writer.emplace(video_path, r.width, r.height, vo);
    if (with_audio) audio.emplace(rq.audio_capture, wav_path);
    if (rq.on_started) rq.on_started(r.fps);
    tracker.emplace(model, detector, static_cast<size_t>(std::max(1, rq.queue_frames)), r.fps, rq.on_tracked, rq.on_tracked_frame,
                    rq.on_tracked_take);
  } catch (const std::exception& e) {
    camera.stop();
    r.error = e.what();
    return r;
  }

  cv::Mat last;
  int64_t last_index = -1;
  int64_t last_frame_us = steady_now_us();
  // A press stops the take only once it is recording (first frame on disk)
  // and ≥ 0.3 s after the press that started it (its bounce): presses made
  // before — queued while the daemon started, or while the camera came up —
  // cannot be a reaction to the recording, and are dropped.
  int64_t recording_since_us = -1;
  const auto record = [&](const Frame& f) {
    const cv::Mat img = f.image.cols == r.width && f.image.rows == r.height
                            ? f.image
                            : f.image(cv::Rect(0, 0, r.width, r.height)).clone();
    writer->write(img);
    if (rq.on_image) rq.on_image(img);
    Frame t = f;
    t.image = img;
    t.index = r.frames;
    tracker->offer(t);
    ++r.frames;
    last = img;
    if (rq.on_frame) rq.on_frame(r.frames, length);
  };
  try {
    while (r.frames < length) {
      bool stop = false;
      while (const auto ev = trigger.wait(std::chrono::microseconds(0))) {
        if (ev->kind == TriggerEvent::Kind::Press && recording_since_us >= 0 && ev->time_us >= recording_since_us &&
            ev->time_us > rq.started_by_us + 300000)
          stop = true;
      }
      if (stop) {
        std::fprintf(stderr, "faceboothd: take stopped by a press after %lld frames\n",
                     static_cast<long long>(r.frames));
        break;
      }
      CameraResult c = camera.next(std::chrono::milliseconds(100));
      if (c.status == CameraResult::Status::Frame) {
        if (r.frames == 0 && audio) audio->start();
        last_frame_us = steady_now_us();
        if (recording_since_us < 0) recording_since_us = last_frame_us;
        if (last_index >= 0) {
          for (int64_t gap = c.frame.index - last_index - 1; gap > 0 && r.frames < length; --gap) {
            Frame fill;
            fill.image = last;
            record(fill);
            ++r.filled;
          }
        }
        last_index = c.frame.index;
        if (r.frames < length) record(c.frame);
      } else if (c.status == CameraResult::Status::EndOfStream) {
        std::fprintf(stderr, "faceboothd: camera %s ended after %lld frames\n", camera.description().c_str(),
                     static_cast<long long>(r.frames));
        break;
      } else if (c.status == CameraResult::Status::Error) {
        r.error = "camera failed: " + c.message;
        break;
      } else if (steady_now_us() - last_frame_us > static_cast<int64_t>(rq.camera_timeout_s * 1e6)) {
        r.error = "camera failed: " + camera.description() + ": no frame for " +
                  std::to_string(rq.camera_timeout_s).substr(0, 4) + " s";
        break;
      }
    }
  } catch (const std::exception& e) {
    r.error = std::string("recording failed: ") + e.what();
  }
  r.take_end_us = steady_now_us();
  if (rq.on_take_end) rq.on_take_end();
  camera.stop();
  if (r.frames == 0 && r.error.empty()) r.error = "camera failed: " + camera.description() + ": no frames";

  // Finish the files; a failed take is kept too (whatever was recorded).
  try {
    if (audio) audio->stop();
    if (r.frames > 0) {
      writer->finish();
      if (with_audio) {
        mux_take_audio(video_path, wav_path, rq.take_path);
        fs::remove(video_path);
        fs::remove(wav_path);
      }
      r.take = rq.take_path;
    }
  } catch (const std::exception& e) {
    if (r.error.empty()) r.error = std::string("recording failed: ") + e.what();
  }
  writer.reset();
  if (!r.error.empty()) {
    tracker->abort();
    return r;
  }
  tracker->finish(rq.take_path);
  try {
    r.track = tracker->result(&r.tracked_live);
    r.track.video = rq.take_path;
    r.track.fps = r.fps;
    r.track.width = r.width;
    r.track.height = r.height;
  } catch (const std::exception& e) {
    r.error = e.what();
  }
  return r;
}

}  // namespace facebooth::daemon
