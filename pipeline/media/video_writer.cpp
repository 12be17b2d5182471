// VideoWriter: our own appsrc pipeline rather than cv::VideoWriter, so that
// timestamps are exact (frame i at i/fps, as a rational), encoder errors
// arrive as GStreamer's message rather than a silent false, and the pixel
// format is pinned to I420 (given BGR, x264 picks 4:4:4 and most players
// refuse the file).
//
//   cv::cvtColor BGR->I420 (BT.601 limited range, SIMD; ~3x faster than
//   videoconvert) ! appsrc (I420, tagged bt601) ! x264enc (CRF)
//     ! High profile (crf 0, lossless: High 4:4:4 Predictive) ! h264parse ! mp4mux ! filesink <temporary>
//
// With audio the encode goes to a scratch file and finish() remuxes it with
// the AAC track into the output's temporary (audio_track.cpp).
#include <gst/app/gstappsrc.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <optional>
#include <string>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/media/internal.h"

namespace facebooth {

using namespace media_detail;

namespace {

// Frames queued ahead of the encoder: enough to keep x264 busy, few enough
// that a fast producer cannot fill memory with raw 1080p frames.
constexpr int kQueuedFrames = 4;
// The track clock of timestamped (variable-rate) video: MPEG's 90 kHz.
constexpr unsigned kTimestampClock = 90000;

// x264's instruction sets. Debian 12's libx264 (0.164), where it uses
// AVX-512, reads memory it never wrote in its macroblock-tree look-ahead at
// some frame sizes and content (of those tried: 320x240, 360x288 (grid),
// 480x480 (d18), 700x700 (vr_4), 854x480; not 352x288, 512x512, 640x360,
// 640x480, 720p, 1080p), so a lossy encode followed whatever the heap held
// (test_media). asm=0, sets up to AVX2, or no mbtree each give one file.
// Where AVX-512 is present x264 gets "AVX2" (x264's name for AVX2 with FMA3,
// BMI1/2, LZCNT and all before), which every AVX-512 CPU has: 1-3 % of a
// replay (docs/benchmarks.md). Elsewhere, and off x86, x264 detects as usual.
std::string x264_instruction_sets() {
#if defined(__x86_64__) || defined(__i386__)
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
      __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2"))
    return " option-string=\"asm=AVX2\"";
#endif
  return "";
}

}  // namespace

struct VideoWriter::Impl {
  std::string path;
  int width = 0, height = 0;
  VideoWriterOptions opt;
  int fps_num = 0, fps_den = 1;
  // GStreamer's default I420 layout: rows 4-byte aligned, planes back to back.
  size_t y_stride = 0, c_stride = 0, frame_bytes = 0;
  cv::Mat i420;  // conversion scratch, reused
  // Declared before the pipeline: destroyed after it, so the temporaries are
  // removed only once nothing writes to them any more.
  AtomicFile output;
  std::optional<AtomicFile> scratch;  // video-only encode when there is audio
  Pipeline pipeline;
  GstElement* appsrc = nullptr;
  int64_t frames = 0;
  bool finished = false;
  // Timestamped frames (variable_frame_rate): a frame's duration is known
  // only when the next one arrives, so each is held back until then.
  struct BufferUnref {
    void operator()(GstBuffer* b) const {
      if (b) gst_buffer_unref(b);
    }
  };
  std::unique_ptr<GstBuffer, BufferUnref> held;
  int64_t first_pts_us = 0, last_pts_us = -1, end_us = 0;  // end_us: where the last frame ends, from the first

  explicit Impl(const std::string& p) : path(p), output(p) {}

  const std::string& encode_target() const { return scratch ? scratch->temp_path() : output.temp_path(); }

  GstBuffer* convert(const cv::Mat& bgr);  // checks the frame, BGR -> an I420 buffer (no timestamps)
  void push(GstBuffer* buf, int64_t pts_us);  // takes buf; pts_us < 0: the fixed rate's next frame

  void fail_if_broken(const char* doing) {
    const std::string err = pending_error(pipeline.get());
    if (!err.empty()) throw Error(path, std::string(doing) + " failed (" + err + ")");
  }
};

VideoWriter::VideoWriter(const std::string& path, int width, int height, VideoWriterOptions options)
    : impl_(std::make_unique<Impl>(path)) {
  Impl& m = *impl_;
  m.width = width;
  m.height = height;
  m.opt = std::move(options);
  if (width <= 0 || height <= 0)
    throw Error(path, "bad frame size " + std::to_string(width) + "x" + std::to_string(height));
  if (width % 2 || height % 2)
    throw Error(path, "frame size " + std::to_string(width) + "x" + std::to_string(height) +
                          " is odd; H.264 4:2:0 needs even width and height (crop or pad the frames)");
  if (!(m.opt.fps > 0 && m.opt.fps <= 1000)) throw Error(path, "bad frame rate " + std::to_string(m.opt.fps));
  if (m.opt.crf < 0 || m.opt.crf > 50) throw Error(path, "crf must be 0..50, got " + std::to_string(m.opt.crf));
  if (!m.opt.audio_from.empty()) {
    if (m.opt.audio_offset_s < 0) throw Error(m.opt.audio_from, "negative audio offset");
    // Checked now, not after minutes of encoding.
    const AudioInfo a = audio_source_info(m.opt.audio_from);
    if (a.duration_s > 0 && m.opt.audio_offset_s >= a.duration_s)
      throw Error(m.opt.audio_from, "audio offset " + std::to_string(m.opt.audio_offset_s) +
                                        " s is past the end of its audio (" + std::to_string(a.duration_s) + " s)");
    m.scratch.emplace(path);  // a second, never-committed temporary beside the output
  }
  ensure_gstreamer();
  // Timestamped frames too state their average rate in the caps: x264's
  // rate control and the muxer (the last sample's duration) want one; the
  // timestamps themselves pass through to the file unchanged.
  gst_util_double_to_fraction(m.opt.fps, &m.fps_num, &m.fps_den);
  const auto up4 = [](size_t v) { return (v + 3) & ~size_t{3}; };
  m.y_stride = up4(static_cast<size_t>(width));
  m.c_stride = up4(static_cast<size_t>(width) / 2);
  m.frame_bytes = m.y_stride * static_cast<size_t>(height) + 2 * m.c_stride * static_cast<size_t>(height / 2);

  const int keyint = std::max(1, static_cast<int>(std::lround(2 * m.opt.fps)));  // a key frame every 2 s: seekable
  m.pipeline = launch(
      "appsrc name=src format=time is-live=false block=false ! "
      // veryfast, not superfast, for every encode.
      // superfast codes a repeated frame's residual against its quantised
      // reference, so a padded clip's repeats no longer decode within
      // repeats_frame()'s 0.1 levels (test_replay: 7 of 8 found), and takes
      // and prepared targets are encoded here too. For replay's result alone
      // it saved about 0.2 s of a 10 s 640x480 replay, but bench_quality came
      // out worse on all 12 different-person pairs of the shared clips:
      // flicker +1-12 %, seam visibility +0.3-5 %, artefacts 0.004 a frame
      // on vr_4 -> d10 where there were none, against a 0.4-0.6 dB better
      // background PSNR (superfast has no macroblock tree and a coarser
      // sub-pixel search).
      "x264enc speed-preset=veryfast pass=qual quantizer=" +
          std::to_string(m.opt.crf) +
          // Quality alone, no VBV: in quality mode x264enc also caps the rate
          // at its `bitrate` (2048 kbit/s by default; a 720p result hits it),
          // and x264's VBV with frame threads plans from the other threads'
          // progress, so a capped encode depends on timing (two runs of one
          // replay can give different files). A zero buffer turns the cap off.
          " vbv-buf-capacity=0" + x264_instruction_sets() +
          // One encoding thread: x264's frame threads each hold their frames
          // and look-ahead (at 1080p about 270 MB with the 3 threads it
          // takes on 2 cores, 175 MB with one), while the composite, not the
          // encoder, is what a replay waits for; and the same input gives
          // the same file on any machine (frame threads' motion search
          // depends on their number).
          " threads=1" +
          " key-int-max=" + std::to_string(keyint) +
          // Timestamped frames without B-frames: decode order is display order,
          // so the muxer's sample durations are exactly the frames' intervals
          // (with reordering, x264 re-derives decode times and the track comes
          // out a frame short).
          std::string(m.opt.variable_frame_rate ? " bframes=0" : "") +
          // crf 0 is lossless, which High profile does not allow: x264 then
          // takes High 4:4:4 Predictive (still 4:2:0), which fewer players
          // decode. Refused with "high profile doesn't support lossless"
          // before, although 0 was accepted.
          std::string(m.opt.crf == 0 ? "" : " ! video/x-h264,profile=high") + " ! h264parse ! mp4mux" +
          // 90 kHz (MPEG's clock) for timestamps that follow no fixed rate: 11 µs steps.
          std::string(m.opt.variable_frame_rate ? " trak-timescale=" + std::to_string(kTimestampClock) : "") +
          " ! filesink name=sink",
      path);
  g_object_set(m.pipeline.by_name("sink"), "location", m.encode_target().c_str(), nullptr);
  m.appsrc = m.pipeline.by_name("src");
  // bt601 is what cvtColor computes and what FFmpeg-based readers assume
  // for untagged video; x264 writes it into the stream's VUI for players.
  GstCaps* caps = gst_caps_new_simple("video/x-raw", "format", G_TYPE_STRING, "I420", "width", G_TYPE_INT, width,
                                      "height", G_TYPE_INT, height, "framerate", GST_TYPE_FRACTION, m.fps_num,
                                      m.fps_den, "colorimetry", G_TYPE_STRING, "bt601", "interlace-mode",
                                      G_TYPE_STRING, "progressive", "pixel-aspect-ratio", GST_TYPE_FRACTION, 1, 1,
                                      nullptr);
  g_object_set(m.appsrc, "caps", caps, nullptr);
  gst_caps_unref(caps);
  if (gst_element_set_state(m.pipeline.get(), GST_STATE_PLAYING) == GST_STATE_CHANGE_FAILURE) {
    const std::string err = pending_error(m.pipeline.get());
    throw Error(path, "cannot start the encoder (" + (err.empty() ? std::string("unknown reason") : err) + ")");
  }
}

VideoWriter::~VideoWriter() = default;  // Impl: pipeline to NULL, then temporaries removed

void VideoWriter::write(const cv::Mat& bgr) {
  if (impl_->opt.variable_frame_rate)
    throw Error(impl_->path, "frame " + std::to_string(impl_->frames) + " has no timestamp (the writer was opened for timestamped frames)");
  impl_->push(impl_->convert(bgr), -1);
}

void VideoWriter::write(const cv::Mat& bgr, int64_t pts_us) {
  Impl& m = *impl_;
  if (!m.opt.variable_frame_rate)
    throw Error(m.path, "a timestamped frame, but the writer was opened for a fixed rate");
  if (pts_us < 0) throw Error(m.path, "frame " + std::to_string(m.frames) + " has a negative timestamp");
  if (m.frames > 0 && pts_us <= m.last_pts_us)
    throw Error(m.path, "frame " + std::to_string(m.frames) + " at " + std::to_string(pts_us) +
                            " us is not after the previous one (" + std::to_string(m.last_pts_us) + " us)");
  GstBuffer* buf = m.convert(bgr);
  if (m.frames == 0) m.first_pts_us = pts_us;
  if (m.held) {
    GST_BUFFER_DURATION(m.held.get()) = static_cast<GstClockTime>(pts_us - m.last_pts_us) * 1000;
    m.push(m.held.release(), m.last_pts_us);
  }
  m.held.reset(buf);
  m.last_pts_us = pts_us;
  ++m.frames;
}

GstBuffer* VideoWriter::Impl::convert(const cv::Mat& bgr) {
  Impl& m = *this;
  if (m.finished || !m.appsrc) throw Error(m.path, "write() after finish()");
  if (bgr.type() != CV_8UC3 || bgr.cols != m.width || bgr.rows != m.height)
    throw Error(m.path, "frame " + std::to_string(m.frames) + " is " + std::to_string(bgr.cols) + "x" +
                            std::to_string(bgr.rows) + (bgr.type() == CV_8UC3 ? "" : " (not 8-bit BGR)") +
                            ", the writer was opened for " + std::to_string(m.width) + "x" +
                            std::to_string(m.height) + " BGR");
  // Back-pressure by polling rather than block=true: a blocked push would
  // never return if the encoder died, and polling lets us see its error.
  const guint64 limit = static_cast<guint64>(kQueuedFrames) * m.frame_bytes;
  while (gst_app_src_get_current_level_bytes(GST_APP_SRC(m.appsrc)) > limit) {
    m.fail_if_broken("encoding");
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  m.fail_if_broken("encoding");

  // cvtColor's I420 is one Mat of h*3/2 rows: Y (w wide), then U and V
  // (w/2 wide, h/2 rows each) packed two rows of chroma per Mat row.
  cv::cvtColor(bgr, m.i420, cv::COLOR_BGR2YUV_I420);
  const size_t w = static_cast<size_t>(m.width), h = static_cast<size_t>(m.height);
  const uchar* src_y = m.i420.data;
  const uchar* src_u = src_y + w * h;
  const uchar* src_v = src_u + (w / 2) * (h / 2);
  GstBuffer* buf = gst_buffer_new_allocate(nullptr, m.frame_bytes, nullptr);
  GstMapInfo map;
  gst_buffer_map(buf, &map, GST_MAP_WRITE);
  uchar* dst_u = map.data + m.y_stride * h;
  uchar* dst_v = dst_u + m.c_stride * (h / 2);
  for (size_t y = 0; y < h; ++y) std::memcpy(map.data + m.y_stride * y, src_y + w * y, w);
  for (size_t y = 0; y < h / 2; ++y) {
    std::memcpy(dst_u + m.c_stride * y, src_u + (w / 2) * y, w / 2);
    std::memcpy(dst_v + m.c_stride * y, src_v + (w / 2) * y, w / 2);
  }
  gst_buffer_unmap(buf, &map);
  return buf;
}

// Fixed rate (pts_us < 0): frame i at i * den / num seconds exactly, as a
// rational, so the muxer writes a constant frame duration and ffprobe reports
// num/den. Timestamped: at pts_us from the first frame, duration already set.
void VideoWriter::Impl::push(GstBuffer* buf, int64_t pts_us) {
  Impl& m = *this;
  if (pts_us < 0) {
    const auto ts = [&](int64_t i) {
      return gst_util_uint64_scale(static_cast<guint64>(i), GST_SECOND * static_cast<guint64>(m.fps_den),
                                   static_cast<guint64>(m.fps_num));
    };
    GST_BUFFER_PTS(buf) = ts(m.frames);
    GST_BUFFER_DURATION(buf) = ts(m.frames + 1) - ts(m.frames);
  } else {
    GST_BUFFER_PTS(buf) = static_cast<GstClockTime>(pts_us - m.first_pts_us) * 1000;
  }
  GST_BUFFER_DTS(buf) = GST_CLOCK_TIME_NONE;
  if (gst_app_src_push_buffer(GST_APP_SRC(m.appsrc), buf) != GST_FLOW_OK) {
    m.fail_if_broken("encoding");
    throw Error(m.path, "encoding failed (the encoder stopped accepting frames)");
  }
  if (pts_us < 0) ++m.frames;
}

int64_t VideoWriter::finish(int64_t end_us) {
  Impl& m = *impl_;
  if (m.finished) return m.frames;
  if (!m.appsrc) throw Error(m.path, "finish() called again after it failed");
  if (m.frames == 0) throw Error(m.path, "no frames were written");
  if (m.held) {
    // The last frame lasts until end_us; without one, as long as the average frame.
    const int64_t average = m.frames > 1 ? (m.last_pts_us - m.first_pts_us) / (m.frames - 1)
                                         : static_cast<int64_t>(std::llround(1e6 / m.opt.fps));
    const int64_t d = end_us > m.last_pts_us ? end_us - m.last_pts_us : std::max<int64_t>(1, average);
    GST_BUFFER_DURATION(m.held.get()) = static_cast<GstClockTime>(d) * 1000;
    m.end_us = m.last_pts_us + d - m.first_pts_us;
    m.push(m.held.release(), m.last_pts_us);
  }
  gst_app_src_end_of_stream(GST_APP_SRC(m.appsrc));
  m.appsrc = nullptr;  // owned by the pipeline, which goes next
  // Only the few queued frames and x264's look-ahead are left to encode.
  const std::string err = run_until_eos(m.pipeline.get(), 300);
  m.pipeline.reset();  // closes the file
  if (!err.empty()) throw Error(m.path, "encoding failed (" + err + ")");

  // The muxer's sample table must hold every frame we pushed; anything else
  // means a silently broken encode.
  const auto boxes = read_mp4_boxes(m.encode_target(), check_regular_file(m.encode_target()));
  if (!boxes.video || boxes.video->samples != m.frames)
    throw Error(m.path, "encoding failed (" + std::to_string(m.frames) + " frames written, " +
                            std::to_string(boxes.video ? boxes.video->samples : 0) + " in the file)");

  if (m.scratch) {
    const double duration_s = m.opt.variable_frame_rate ? static_cast<double>(m.end_us) * 1e-6
                                                        : static_cast<double>(m.frames) * m.fps_den / m.fps_num;
    ensure_gstreamer();
    const AacEncoder enc = pick_aac_encoder(2, m.path);
    // Start the source that much later: the encoder's priming silence then
    // stands in for it, and the audio heard at time t is the source's
    // offset + t, in sync with frame t * fps.
    const PcmAudio audio = decode_audio(m.opt.audio_from, m.opt.audio_offset_s, duration_s, enc.priming_samples);
    mux_with_audio(m.scratch->temp_path(), audio, enc, m.output.temp_path(), m.path,
                   m.opt.variable_frame_rate ? kTimestampClock : 0);
  }
  m.output.commit();
  m.finished = true;
  return m.frames;
}

}  // namespace facebooth
