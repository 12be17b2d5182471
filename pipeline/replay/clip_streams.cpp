// The two clips' streams (stages.h), opened while the retime runs.
#include <chrono>

#include "pipeline/common/error.h"
#include "pipeline/replay/stages.h"

namespace facebooth {

ClipStreams::ClipStreams(const TrackedClip& s, const TrackedClip& t)
    : source(s.video, s.track.frames.size()), target(t.video, t.track.frames.size()), target_video_(t.video) {
  // The decoders' start took 0.05 s each, with the other core idle, at the
  // start of a 10 s 640×480 replay (and, for the source, again at the first
  // pass's start): both happen here, beside the retime.
  opened_ = std::async(std::launch::async, [this] {
    const cv::Size first = target.at(0).size();
    source.at(0);  // the passes read on from here (the retime map is non-decreasing)
    return first;
  });
}

ClipStreams::~ClipStreams() {
  if (opened_.valid()) opened_.wait();
}

cv::Size ClipStreams::output_size() {
  const auto t0 = std::chrono::steady_clock::now();
  const cv::Size size = opened_.get();
  decode_wait_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if ((size.width & 1) || (size.height & 1))
    throw Error(target_video_, "odd frame size " + std::to_string(size.width) + "x" + std::to_string(size.height) +
                                   " (H.264 4:2:0 needs even sizes)");
  return size;
}

}  // namespace facebooth
