// facebooth media: reading and writing video files, and probing them.
//
// Contract:
// - probe(path) describes a file without decoding it: codec, size, fps, frame
//   count, duration, audio. GstDiscoverer gives codecs, size, rate and audio
//   format. frame_count is the count ffprobe reports: for MP4/MOV the video
//   track's sample count (read from the moov box); for containers without a
//   sample table (MPEG-PS .mpg, AVI, fragmented MP4, ...) the packets counted
//   by demuxing the whole file (no decoding). duration_s is the video
//   stream's (MP4: its mdhd; else frame_count / fps, or the packets' span
//   for a variable rate). variable_frame_rate: the frame intervals differ (MP4:
//   its sample durations; else the packets' timestamps), and then fps is the
//   average, frame_count / duration_s, whatever rate the container states
//   (phone and web clips often say 30/1). AudioInfo.duration_s is
//   the audio stream's, priming excluded (as ffprobe reports it, ±1 frame).
//   Errors, each one line "<path>: <problem>": "file does not exist", "is a
//   directory, not a file", "empty file", "not a video file (no video
//   stream)" (text, WAV, anything without video), "not a video file (a still
//   image)", "truncated or corrupt (...)" (an MP4 box that runs past the end
//   of the file, no moov box, a file that starts like a video container but
//   cannot be read). A cut MPEG-PS has no length to check against: it probes
//   as the shorter video it now is.
// - VideoReader decodes any video OpenCV's FFmpeg backend can (H.264/HEVC in
//   MP4, MPEG-1 in MPG, MJPEG in AVI; GStreamer as a second chance), frame by
//   frame, 8-bit BGR, each Frame owning its pixels. pts_us comes from the
//   stream's timestamps (a variable-frame-rate file's from its container,
//   by one extra demux pass: decoders guess the last frames' times), from 0,
//   strictly increasing (a missing or repeated stamp is
//   replaced by the previous one plus 1/fps). The constructor throws the same
//   one-line Errors as probe(); read() returns false at the end of the
//   stream, and throws Error(path, "truncated or corrupt (decoding stopped at
//   frame i of n)") if it ends more than max(2, 1 %) frames short of
//   frame_count. skip() steps over a frame, giving only its pts_us (cheaper
//   than read(): no conversion to BGR).
// - VideoWriter encodes BGR frames to H.264 (High profile, yuv420p, BT.601
//   limited range, tagged) in MP4, at a fixed rational fps (29.97 is written
//   30000/1001), frame i at exactly i/fps; or, with variable_frame_rate, each
//   frame at the timestamp it is given (a variable-frame-rate clip's own
//   timing, to the 90 kHz track clock; no B-frames; the last frame lasts one
//   average frame, 1/fps, as the muxer stores it, and finish()'s end time
//   sets the audio's length); a key frame every 2 s; quality (crf) alone
//   sets the rate, no bitrate cap, so the same frames give the same file
//   whatever the timing of the writes (tests/media). Width and
//   height must be even (4:2:0): an odd size is refused by the constructor
//   with an Error naming the output, rather than silently padded or cropped
//   (the caller decides which). Frames go to a temporary file beside the
//   output; finish() muxes the audio (if any), checks the file holds every
//   frame, and renames into place. If finish() is never called (an
//   exception), nothing appears under the output name, an existing file
//   there is untouched, and the temporaries are removed.
//   Audio: taken from `audio_from` (any file with an audio stream, video
//   files included), starting at `audio_offset_s` into it, cut to the
//   video's duration (the last frame's end), re-encoded to AAC (mono or stereo, source rate when
//   AAC allows it, else 48 kHz). The encoder's priming delay is compensated,
//   so the sound heard at output time t is the source's offset + t (measured
//   error < 1 ms); the first ~21 ms are the encoder's priming silence. Where
//   the source ends early the rest is silence. Errors: `audio_from` missing
//   or without an audio stream, or an offset past its end -- thrown by the
//   constructor, before any encoding, naming `audio_from`.
// Cost: probe is ~10-30 ms (MP4: only the moov box is read; MPEG-PS: one
// demux pass at disk speed). Decoding 640x480 H.264 runs at ~300-600 fps,
// encoding (x264 veryfast, crf 18) at ~60-100 fps on the 2-core build host
// under load; the audio mux re-reads the encoded video once (a fraction of
// the encode time). Memory: the writer queues at most 4 raw frames; the audio
// window is held as PCM (~11 MB a minute at 48 kHz stereo).
// Threads: one object per thread; distinct objects may be used concurrently.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/common/frame.h"

namespace facebooth {

struct AudioInfo {
  std::string codec;
  int sample_rate = 0;
  int channels = 0;
  double duration_s = 0;
};

struct VideoInfo {
  std::string path;
  std::string container;  // e.g. "mp4", "mov", "mpeg", "avi", "matroska"; "raw" for a bare stream
  std::string codec;      // e.g. "h264", "hevc", "mpeg1video", "mjpeg"
  int width = 0;
  int height = 0;
  double fps = 0;           // the nominal rate; a variable-rate clip's average (frame_count / duration_s)
  bool variable_frame_rate = false;  // frame intervals differ (a phone's or web clip's; MP4: its stts)
  int64_t frame_count = 0;  // always known: probe() throws rather than return 0
  double duration_s = 0;
  // The first frame's presentation time on the file's own clock, the one its
  // audio is stamped on: a clip whose picture starts 0.5 s into its sound (an
  // MP4 with a leading empty edit, a cut MPEG-PS) says 0.5. The frames' own
  // times (Frame::pts_us) count from the first frame; their sound is at
  // start_s + pts on the audio's clock (VideoWriterOptions::audio_offset_s).
  double start_s = 0;
  std::optional<AudioInfo> audio;
};

VideoInfo probe(const std::string& path);


class VideoReader {
 public:
  explicit VideoReader(const std::string& path);
  ~VideoReader();
  VideoReader(const VideoReader&) = delete;
  VideoReader& operator=(const VideoReader&) = delete;

  const VideoInfo& info() const;
  // Next frame; false at the end of the stream.
  bool read(Frame& out);
  // The next frame's pts_us (the same read() gives) without its pixels:
  // decoded, not converted to BGR. Same end and truncation rules.
  bool skip(int64_t& pts_us);

 private:
  bool next(cv::Mat* image, int64_t& pts_us);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct VideoWriterOptions {
  double fps = 30;            // fixed rate; with variable_frame_rate the average (key-frame spacing)
  // Frames carry their own timestamps (write(bgr, pts_us)), kept as they are
  // (90 kHz track clock): a variable-frame-rate clip's timing, frame for frame.
  bool variable_frame_rate = false;
  std::string audio_from;     // file whose first audio stream becomes the output's (AAC); empty: none
  double audio_offset_s = 0;  // where in audio_from the output's audio starts
  int crf = 18;               // x264 quality, 0..50 (lower is better); 18: ~1.7 levels mean error;
                              // 0: lossless (High 4:4:4 Predictive profile, not High)
};

class VideoWriter {
 public:
  VideoWriter(const std::string& path, int width, int height, VideoWriterOptions options);
  ~VideoWriter();
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  // 8-bit BGR of the size given at construction; throws Error otherwise, or
  // if the encoder has failed. Blocks while 4 frames wait for the encoder.
  void write(const cv::Mat& bgr);
  // variable_frame_rate only: the frame shown from pts_us (µs; the first
  // frame's time becomes 0) until the next one's. Strictly increasing.
  void write(const cv::Mat& bgr, int64_t pts_us);
  // Flush, mux audio, rename into place. Returns the number of frames written.
  // Throws Error if no frame was written. A second call returns the count.
  // end_us (timestamped frames): where the clip ends, on the same clock as
  // pts_us (its duration): the audio is cut there; 0: one average frame after
  // the last frame.
  int64_t finish(int64_t end_us = 0);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace facebooth
