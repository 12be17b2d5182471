// facebooth media: reading and writing video files, and probing them.
//
// Contract:
// - probe(path) describes a file without decoding every frame where the
//   container knows its length: codec, size, fps, frame count, duration,
//   audio. frame_count is the count ffprobe reports (container's, else counted
//   by demuxing). Throws Error("<path>: <problem>") for a missing, empty,
//   truncated or non-video file.
// - VideoReader decodes any video OpenCV/GStreamer can (H.264/HEVC in MP4,
//   MPEG-1 in MPG, MJPEG in AVI), frame by frame, BGR, with presentation
//   timestamps. The constructor throws the same one-line Errors as probe();
//   read() returns false at the end of the stream, and throws Error if the
//   stream breaks off before its announced length (truncated file).
// - VideoWriter encodes BGR frames to H.264 yuv420p MP4 that common players
//   play, at a fixed fps. Frames go to a temporary file beside the output;
//   finish() muxes the audio (if any) and renames into place. If finish() is
//   never called (an exception), nothing appears under the output name.
//   Audio: copied from `audio_from` (any file with an audio stream), starting
//   at `audio_offset_s` into that file, cut to the video's duration, so that
//   audio and video start together. Empty `audio_from`: no audio track.
// Cost: decode/encode dominate; x264 "veryfast" preset (~200 fps at 640x480 on
// one core).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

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
  std::string container;  // e.g. "mp4", "mpeg", "avi"
  std::string codec;      // e.g. "h264", "hevc", "mpeg1video", "mjpeg"
  int width = 0;
  int height = 0;
  double fps = 0;
  int64_t frame_count = 0;  // 0 when unknown
  double duration_s = 0;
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

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct VideoWriterOptions {
  double fps = 30;
  std::string audio_from;     // file whose audio track is copied; empty: none
  double audio_offset_s = 0;  // where in audio_from the output's audio starts
  int crf = 18;               // x264 quality (lower is better)
};

class VideoWriter {
 public:
  VideoWriter(const std::string& path, int width, int height, VideoWriterOptions options);
  ~VideoWriter();
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  void write(const cv::Mat& bgr);  // size must match; throws Error otherwise
  // Flush, mux audio, rename into place. Returns the number of frames written.
  int64_t finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace facebooth
