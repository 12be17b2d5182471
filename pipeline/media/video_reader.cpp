// VideoReader: OpenCV's FFmpeg backend for decoding (it is the most tolerant
// of odd files and gives BGR directly), probe() for the description and for
// the frame count that truncation is judged against.
#include <algorithm>
#include <cmath>
#include <opencv2/videoio.hpp>

#include "pipeline/common/error.h"
#include "pipeline/media/internal.h"
#include "pipeline/media/media.h"

namespace facebooth {

namespace {

// Decoders may legitimately drop a frame or two at the end (an incomplete
// last GOP, an edit list); a file that stops short of more than this is cut.
int64_t truncation_tolerance(int64_t frame_count) { return std::max<int64_t>(2, frame_count / 100); }

}  // namespace

struct VideoReader::Impl {
  VideoInfo info;
  cv::VideoCapture cap;
  int64_t next_index = 0;
  int64_t last_pts_us = -1;
  bool ended = false;
  std::vector<int64_t> container_pts_us;  // variable frame rate: the container's, display order
};

VideoReader::VideoReader(const std::string& path) : impl_(std::make_unique<Impl>()) {
  impl_->info = probe(path);  // the one-line errors for missing/empty/corrupt files
  // FFmpeg first; GStreamer as a second chance for what FFmpeg refuses.
  for (const int api : {cv::CAP_FFMPEG, cv::CAP_GSTREAMER}) {
    if (impl_->cap.open(path, api) && impl_->cap.isOpened()) break;
  }
  if (!impl_->cap.isOpened())
    throw Error(path, "cannot be decoded (" + impl_->info.codec + " in " + impl_->info.container + ")");
  // The decoder's size wins over the container's: it includes rotation
  // metadata that FFmpeg applies.
  const int w = static_cast<int>(impl_->cap.get(cv::CAP_PROP_FRAME_WIDTH));
  const int h = static_cast<int>(impl_->cap.get(cv::CAP_PROP_FRAME_HEIGHT));
  if (w > 0 && h > 0) {
    impl_->info.width = w;
    impl_->info.height = h;
  }
  // A variable rate's timing is the container's: FFmpeg guesses the times of
  // the frames it drains at the end (measured: the last two of a 45-frame clip
  // 10-20 ms off), which a constant rate hides and a variable one does not.
  if (impl_->info.variable_frame_rate) {
    using namespace media_detail;
    if (looks_like_mp4(path)) {  // the sample table (stts + ctts): exact, no demuxing
      const Mp4Boxes b = read_mp4_boxes(path, check_regular_file(path));
      if (b.video) impl_->container_pts_us = b.video->pts_us;
    } else {
      impl_->container_pts_us = count_streams(path).video_pts_us;
    }
  }
}

VideoReader::~VideoReader() = default;

const VideoInfo& VideoReader::info() const { return impl_->info; }

bool VideoReader::read(Frame& out) {
  cv::Mat image;  // fresh each time: a caller's earlier Frame keeps its pixels
  int64_t pts = 0;
  if (!next(&image, pts)) return false;
  out.image = std::move(image);
  out.pts_us = pts;
  out.index = impl_->next_index - 1;
  return true;
}

bool VideoReader::skip(int64_t& pts_us) { return next(nullptr, pts_us); }

bool VideoReader::next(cv::Mat* image, int64_t& pts_us) {
  Impl& m = *impl_;
  if (m.ended) return false;
  // grab() decodes; retrieve() converts to BGR. The timestamp is the grab's.
  const bool got = m.cap.grab() && (!image || (m.cap.retrieve(*image) && !image->empty()));
  if (!got) {
    m.ended = true;
    m.cap.release();
    const int64_t expected = m.info.frame_count;
    if (expected > 0 && m.next_index < expected - truncation_tolerance(expected))
      throw Error(m.info.path, "truncated or corrupt (decoding stopped at frame " +
                                   std::to_string(m.next_index) + " of " + std::to_string(expected) + ")");
    return false;
  }
  if (image && image->type() != CV_8UC3) throw Error(m.info.path, "decoder returned a non-BGR frame");

  const double fps = m.info.fps > 0 ? m.info.fps : 30.0;
  const int64_t step_us = std::llround(1e6 / fps);
  const double ms = m.cap.get(cv::CAP_PROP_POS_MSEC);
  int64_t pts = std::isfinite(ms) && ms >= 0 ? std::llround(ms * 1000.0) : -1;
  // Frame timestamps must be strictly increasing for the later stages
  // (retiming keys on them). Missing or repeated stamps (some MPEG-1 and
  // AVI files) are replaced by the previous one plus a frame period.
  const size_t i = static_cast<size_t>(m.next_index);
  if (i < m.container_pts_us.size()) pts = m.container_pts_us[i];
  if (pts < 0 || pts <= m.last_pts_us) pts = m.last_pts_us < 0 ? 0 : m.last_pts_us + step_us;
  m.last_pts_us = pts;
  pts_us = pts;
  ++m.next_index;
  return true;
}

}  // namespace facebooth
