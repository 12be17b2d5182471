#include "capture/fake_camera.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "pipeline/common/error.h"
#include "pipeline/media/media.h"

namespace facebooth {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Sources throw Error for anything wrong with the file; FakeCamera turns that
// into its own subject ("fake:<source>: ...") in start() and next().
class FakeCamera::Source {
 public:
  virtual ~Source() = default;
  virtual bool read(cv::Mat& out) = 0;  // false at the end
  virtual void rewind() = 0;
  virtual double fps() const = 0;  // 0: the file doesn't say
  virtual cv::Size size() const = 0;
};

namespace {

class ImageFolderSource final : public FakeCamera::Source {
 public:
  explicit ImageFolderSource(const fs::path& dir) {
    for (const auto& entry : fs::directory_iterator(dir)) {
      std::string ext = entry.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
      if (entry.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg")) {
        files_.push_back(entry.path());
      }
    }
    if (files_.empty()) throw Error("no .png/.jpg/.jpeg images in folder");
    // Plain lexicographic order: the same order `ls` shows, no surprises
    // from locale-dependent or "natural" sorting.
    std::sort(files_.begin(), files_.end());
    size_ = decode(files_.front()).size();
  }

  bool read(cv::Mat& out) override {
    if (pos_ >= files_.size()) return false;
    out = decode(files_[pos_++]);
    return true;
  }
  void rewind() override { pos_ = 0; }
  double fps() const override { return 0; }
  cv::Size size() const override { return size_; }

 private:
  static cv::Mat decode(const fs::path& file) {
    cv::Mat img = cv::imread(file.string(), cv::IMREAD_COLOR);
    if (img.empty()) throw Error(file.filename().string(), "cannot be decoded as an image");
    return img;
  }

  std::vector<fs::path> files_;
  size_t pos_ = 0;
  cv::Size size_;
};

class VideoSource final : public FakeCamera::Source {
 public:
  explicit VideoSource(std::string path) : path_(std::move(path)), reader_(std::make_unique<VideoReader>(path_)) {}

  bool read(cv::Mat& out) override {
    Frame f;
    if (!reader_->read(f)) return false;
    out = std::move(f.image);
    return true;
  }
  // VideoReader has no seek; reopening is cheap next to decoding a loop.
  void rewind() override { reader_ = std::make_unique<VideoReader>(path_); }
  double fps() const override { return reader_->info().fps; }
  cv::Size size() const override { return {reader_->info().width, reader_->info().height}; }

 private:
  std::string path_;
  std::unique_ptr<VideoReader> reader_;
};

std::unique_ptr<FakeCamera::Source> open_source(const std::string& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return std::make_unique<ImageFolderSource>(path);
  if (!fs::exists(path, ec)) throw Error("no such file or folder");
  return std::make_unique<VideoSource>(path);
}

}  // namespace

FakeCamera::FakeCamera(FakeCameraOptions options) : options_(std::move(options)) {
  // Option errors are config errors: report them when the config is read,
  // not at the first button press.
  const auto bad = [this](const std::string& what) { throw Error(description(), what); };
  if (options_.source.empty()) bad("no source file or folder given");
  if (!(options_.fps >= 0) || !std::isfinite(options_.fps)) bad("fps must be a positive number");
  if (options_.drop_every < 0) bad("drop_every must be >= 0");
  for (const auto d : options_.drop) {
    if (d < 0) bad("drop indices must be >= 0");
  }
  for (const auto& s : options_.stalls) {
    if (s.at < 0 || !(s.seconds >= 0) || !std::isfinite(s.seconds)) bad("stall needs a frame >= 0 and seconds >= 0");
  }
}

FakeCamera::~FakeCamera() { stop(); }

std::string FakeCamera::description() const { return "fake:" + options_.source; }

void FakeCamera::start() {
  if (started_) throw std::logic_error(description() + ": start() on a started camera");
  try {
    source_ = open_source(options_.source);
  } catch (const Error& e) {
    throw Error(subject_message(e.what()));
  }
  const cv::Size size = source_->size();
  double fps = options_.fps > 0 ? options_.fps : source_->fps();
  if (!(fps > 0)) fps = 25;  // folders have no rate of their own
  format_ = {size.width, size.height, fps, "BGR3"};

  ended_ = false;
  error_.clear();
  seq_ = 0;
  delivered_ = 0;
  shift_us_ = 0;
  pending_.reset();
  not_before_ = Clock::now();
  started_ = true;
  // Decode frame 0 before the clock starts, so it is on time like every other
  // frame; a source that can't give even one frame can't start.
  if (auto status = fill_pending()) {
    const std::string why = status->status == CameraResult::Status::Error ? status->message
                                                                          : description() + ": no frames";
    stop();
    throw Error(why);
  }
  origin_us_ = steady_now_us();
}

void FakeCamera::stop() {
  started_ = false;
  pending_.reset();
  source_.reset();
}

bool FakeCamera::dropped(int64_t seq) const {
  if (options_.drop_every > 0 && (seq + 1) % options_.drop_every == 0) return true;
  return std::find(options_.drop.begin(), options_.drop.end(), seq) != options_.drop.end();
}

bool FakeCamera::read_source(cv::Mat& out) {
  if (!source_->read(out)) {
    if (!options_.loop) return false;
    source_->rewind();
    if (!source_->read(out)) throw Error("no frames after rewinding");
  }
  if (out.cols != format_.width || out.rows != format_.height || out.type() != CV_8UC3) {
    // A camera never changes size mid-stream; consumers rely on format().
    throw Error("frame " + std::to_string(seq_) + " is " + std::to_string(out.cols) + "x" +
                std::to_string(out.rows) + ", the stream is " + std::to_string(format_.width) + "x" +
                std::to_string(format_.height) + " BGR");
  }
  return true;
}

std::string FakeCamera::subject_message(const std::string& message) const {
  // VideoReader's errors already start with the path; don't say it twice.
  const std::string prefix = options_.source + ": ";
  const bool named = message.compare(0, prefix.size(), prefix) == 0;
  return description() + ": " + (named ? message.substr(prefix.size()) : message);
}

CameraResult FakeCamera::fail(const std::string& problem) {
  error_ = subject_message(problem);
  pending_.reset();
  return CameraResult::error(error_);
}

std::optional<CameraResult> FakeCamera::fill_pending() {
  try {
    while (!pending_) {
      for (const auto& s : options_.stalls) {
        if (s.at != seq_) continue;
        const auto stall = std::chrono::microseconds(std::llround(s.seconds * 1e6));
        shift_us_ += stall.count();
        not_before_ = std::max(not_before_, Clock::now()) + stall;
      }
      cv::Mat img;
      if (!read_source(img)) {
        ended_ = true;
        return CameraResult::end_of_stream();
      }
      if (dropped(seq_)) {
        ++seq_;  // its content is consumed: the scene moved on without it
        continue;
      }
      pending_ = std::move(img);
    }
  } catch (const Error& e) {
    return fail(e.what());
  }
  return std::nullopt;
}

CameraResult FakeCamera::next(std::chrono::microseconds timeout) {
  if (!started_) return CameraResult::error(description() + ": not started");
  if (!error_.empty()) return CameraResult::error(error_);
  if (ended_) return CameraResult::end_of_stream();
  if (options_.disconnect_after >= 0 && delivered_ >= options_.disconnect_after) {
    return fail("disconnected after " + std::to_string(delivered_) + " frames");
  }
  // Decode before waiting: the wait then absorbs the decode time.
  if (auto status = fill_pending()) return *status;

  const int64_t pts = std::llround(static_cast<double>(seq_) * 1e6 / format_.fps) + shift_us_;
  const Clock::time_point due =
      options_.pace == FakeCameraOptions::Pace::Real ? from_steady_us(origin_us_ + pts) : not_before_;
  const Clock::time_point deadline = Clock::now() + timeout;
  if (due > deadline) {
    std::this_thread::sleep_until(deadline);
    return CameraResult::timeout();
  }
  std::this_thread::sleep_until(due);

  Frame f;
  f.image = std::move(*pending_);
  pending_.reset();
  f.pts_us = pts;
  f.index = seq_++;
  ++delivered_;
  return CameraResult::of(std::move(f));
}

}  // namespace facebooth
