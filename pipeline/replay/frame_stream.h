// replay's frame streams: neither clip is held decoded whole.
//
// - FrameCursor: a clip's frames decoded in order, one held at a time. at(k)
//   reads forward to frame k; a k before the one held reopens the file and
//   reads from the start (the retime map is non-decreasing, so replay never
//   does in its passes); frames stepped over are decoded, not converted
//   (VideoReader::skip). A file with fewer frames than its track is an Error
//   "<video>: has N frames but its track has M" when the missing frame is asked for.
// - PairPrefetcher: the (source, target) frames of a list of pairs decoded on
//   its own thread, at most `depth` pairs ahead of the caller (a bounded
//   queue), so decoding overlaps the caller's align / blend / encode. A pair
//   whose source frame is not wanted gets an empty source Mat (the source
//   cursor does not move for it). next() rethrows the decoding thread's
//   Error; several threads may call it, each pair goes to one of them.
//   Destroying it stops and joins the thread.
// Memory: one frame per cursor, plus depth pairs in the queue.
// Threads: a FrameCursor is used by one thread at a time; a PairPrefetcher
//   owns its two cursors' use until it is destroyed; next() is thread-safe.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/common/frame.h"

namespace facebooth {

class VideoReader;

class FrameCursor {
 public:
  FrameCursor(std::string video, size_t track_frames);
  ~FrameCursor();
  FrameCursor(const FrameCursor&) = delete;
  FrameCursor& operator=(const FrameCursor&) = delete;
  // Frame k's pixels (shared with the cursor until it moves on: do not write).
  cv::Mat at(size_t k);

 private:
  std::string video_;
  size_t track_frames_;
  std::unique_ptr<VideoReader> reader_;
  Frame held_;
  int64_t index_ = -1;  // the frame held; -1: none
};

struct FramePair {
  size_t k = 0;
  cv::Mat source, target;
};

class PairPrefetcher {
 public:
  // pairs[k] = {source frame, target frame}; want_source[k] false: no source pixels needed.
  PairPrefetcher(FrameCursor& source, FrameCursor& target, std::vector<std::pair<int, int>> pairs,
                 std::vector<uint8_t> want_source, size_t depth = 4);
  ~PairPrefetcher();
  PairPrefetcher(const PairPrefetcher&) = delete;
  PairPrefetcher& operator=(const PairPrefetcher&) = delete;
  // The next pair (in order; from several threads each gets its own); false
  // once every pair has been handed out.
  bool next(FramePair& out);

 private:
  void run();
  FrameCursor& source_;
  FrameCursor& target_;
  std::vector<std::pair<int, int>> pairs_;
  std::vector<uint8_t> want_source_;
  size_t depth_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<FramePair> queue_;
  size_t taken_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
  std::thread thread_;
};

}  // namespace facebooth
