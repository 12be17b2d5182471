// FrameCursor and PairPrefetcher (frame_stream.h).
#include "pipeline/replay/frame_stream.h"

#include "pipeline/common/error.h"
#include "pipeline/media/media.h"

namespace facebooth {

FrameCursor::FrameCursor(std::string video, size_t track_frames)
    : video_(std::move(video)), track_frames_(track_frames) {}

FrameCursor::~FrameCursor() = default;

cv::Mat FrameCursor::at(size_t k) {
  const int64_t want = static_cast<int64_t>(k);
  if (!reader_ || want < index_) {
    reader_ = std::make_unique<VideoReader>(video_);
    index_ = -1;
    held_ = Frame{};
  }
  while (index_ < want) {
    // Frames stepped over are not converted to BGR.
    int64_t pts = 0;
    const bool got = index_ + 1 < want ? reader_->skip(pts) : reader_->read(held_);
    if (!got)
      throw Error(video_, "has " + std::to_string(index_ + 1) + " frames but its track has " +
                              std::to_string(track_frames_));
    if (index_ + 1 < want) held_ = Frame{};
    ++index_;
  }
  return held_.image;
}

PairPrefetcher::PairPrefetcher(FrameCursor& source, FrameCursor& target, std::vector<std::pair<int, int>> pairs,
                               std::vector<uint8_t> want_source, size_t depth)
    : source_(source),
      target_(target),
      pairs_(std::move(pairs)),
      want_source_(std::move(want_source)),
      depth_(depth < 1 ? 1 : depth) {
  thread_ = std::thread([this] { run(); });
}

PairPrefetcher::~PairPrefetcher() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  changed_.notify_all();
  thread_.join();
}

void PairPrefetcher::run() {
  try {
    for (size_t k = 0; k < pairs_.size(); ++k) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        changed_.wait(lock, [&] { return stop_ || queue_.size() < depth_; });
        if (stop_) return;
      }
      FramePair p;
      p.k = k;
      if (k < want_source_.size() && want_source_[k]) p.source = source_.at(static_cast<size_t>(pairs_[k].first));
      p.target = target_.at(static_cast<size_t>(pairs_[k].second));
      {
        std::lock_guard<std::mutex> lock(mutex_);
        queue_.push_back(std::move(p));
      }
      changed_.notify_all();
    }
  } catch (...) {
    std::lock_guard<std::mutex> lock(mutex_);
    error_ = std::current_exception();
  }
  changed_.notify_all();
}

bool PairPrefetcher::next(FramePair& out) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (taken_ >= pairs_.size()) return false;
  ++taken_;  // this caller's pair, whichever thread the next one goes to
  changed_.wait(lock, [&] { return !queue_.empty() || error_; });
  if (queue_.empty()) std::rethrow_exception(error_);
  out = std::move(queue_.front());
  queue_.pop_front();
  lock.unlock();
  changed_.notify_all();
  return true;
}

}  // namespace facebooth
