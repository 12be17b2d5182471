// facebooth media, private: helpers shared by probe.cpp, video_reader.cpp,
// video_writer.cpp and audio_track.cpp. Not part of the stage's API; only
// files in pipeline/media include it.
//
// - GStreamer plumbing: initialisation, owning pointers, waiting on a bus.
// - inspect(): what GstDiscoverer says about a file (any file, audio-only
//   included), plus the checks every entry point shares (missing, empty,
//   directory). probe() adds the video-specific rules on top.
// - read_mp4_boxes(): the sample counts and durations an MP4/MOV stores in its
//   moov box, read directly because the discoverer does not give them, and a
//   structural truncation check (a box that runs past the end of the file).
// - count_streams(): demux (no decode) a whole file and count packets, for
//   containers that do not store a sample count (MPEG-PS, fragmented MP4, ...).
#pragma once

#include <gst/gst.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/media/media.h"

namespace facebooth::media_detail {

// gst_init_check; safe to call any number of times from any thread.
void ensure_gstreamer();

struct GstObjectUnref {
  void operator()(gpointer p) const {
    if (p) gst_object_unref(p);
  }
};
template <typename T>
using GstPtr = std::unique_ptr<T, GstObjectUnref>;
using ElementPtr = GstPtr<GstElement>;

// A pipeline that is set to GST_STATE_NULL before it is released, so that
// streaming threads are joined before anything they point at goes away.
class Pipeline {
 public:
  Pipeline() = default;
  explicit Pipeline(GstElement* p) : p_(p) {}
  ~Pipeline() { reset(); }
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;
  Pipeline(Pipeline&& o) noexcept : p_(o.p_) { o.p_ = nullptr; }
  Pipeline& operator=(Pipeline&& o) noexcept {
    if (this != &o) {
      reset();
      p_ = o.p_;
      o.p_ = nullptr;
    }
    return *this;
  }
  GstElement* get() const { return p_; }
  GstElement* by_name(const char* name) const;  // owned by the pipeline, not ref'd
  void reset();

 private:
  GstElement* p_ = nullptr;
};

// Builds a pipeline from a gst_parse_launch description; throws Error(subject, ...).
Pipeline launch(const std::string& description, const std::string& subject);

// Sets the pipeline to PLAYING (if not already) and waits for EOS or an error.
// Returns an empty string at EOS, else the error text (one line); "timed out"
// after timeout_s.
std::string run_until_eos(GstElement* pipeline, double timeout_s);
// The text of an ERROR message, one line.
std::string error_text(GstMessage* msg);
// Pops a pending error from the bus without waiting; empty when there is none.
std::string pending_error(GstElement* pipeline);

// Checks shared by every entry point: the path names a non-empty regular file.
// Throws Error(path, "file does not exist" | "is a directory" | "empty file").
int64_t check_regular_file(const std::string& path);

// Magic-number sniffing: does the file start like a container or elementary
// stream that normally holds video? Used to tell "corrupt video" from "not a
// video file" when GStreamer cannot read it at all.
bool looks_like_video_container(const std::string& path);
bool looks_like_mp4(const std::string& path);

struct Inspection {
  std::string container;  // "" when the file is a bare stream
  bool has_video = false;
  bool video_is_image = false;
  std::string video_codec;
  int width = 0, height = 0;
  int fps_num = 0, fps_den = 1;
  bool has_audio = false;
  AudioInfo audio;            // duration_s is the whole file's until refined
  double duration_s = 0;      // of the whole file, as GStreamer reports it
};
// Runs GstDiscoverer. Throws Error(path, "not a video file (...)" or
// "truncated or corrupt (...)") when it cannot read the file at all.
Inspection inspect(const std::string& path);

struct Mp4Track {
  int64_t samples = 0;
  double duration_s = 0;
  bool variable_rate = false;  // its sample durations differ (irregular_intervals), the last aside
  std::vector<int64_t> pts_us;  // video: presentation times (stts + ctts), display order, from the first
  double start_s = 0;  // video: the first frame's time on the file's clock (edit lists applied), see VideoInfo
};
// The frame-rate rule shared by probe() and frame_timing(): frame intervals
// (seconds) from `shortest` to `longest` are a variable rate when they differ
// by more than 1.5 ms and 10 % (a 1 ms track clock's 33/34 ms steps are not).
bool irregular_intervals(double shortest, double longest);
struct Mp4Boxes {
  std::optional<Mp4Track> video;  // first 'vide' track
  std::optional<Mp4Track> audio;  // first 'soun' track
};
// Throws Error(path, "truncated or corrupt (...)") when a top-level box runs
// past the end of the file or there is no moov box.
Mp4Boxes read_mp4_boxes(const std::string& path, int64_t file_size);

struct StreamCount {
  int64_t video_packets = 0;
  double video_duration_s = 0;  // last packet end - first packet start
  bool video_variable_rate = false;  // irregular intervals between the packets' sorted timestamps
  // The packets' presentation times, sorted (= display order), from the
  // first; empty unless every packet is stamped.
  std::vector<int64_t> video_pts_us;
  double video_start_s = 0;  // the first video packet's stream time (VideoInfo::start_s)
  double audio_duration_s = 0;
};
// Demuxes the whole file (parsebin, no decoding). Throws Error(path,
// "truncated or corrupt (...)") when demuxing fails.
StreamCount count_streams(const std::string& path);

// Audio for VideoWriter (audio_track.cpp).
struct PcmAudio {
  int rate = 0;
  int channels = 0;
  std::vector<int16_t> samples;  // interleaved S16
};
// The audio stream of `path` (any file GStreamer reads, audio-only included).
// Throws Error(path, ...) when it is unreadable or has no audio stream.
AudioInfo audio_source_info(const std::string& path);
// The AAC encoder to use and its priming delay: the samples of silence it
// puts before the first input sample. mp4mux writes no edit list to hide
// them, so we compensate by starting the audio that much later (measured
// with a tone onset: FFmpeg's encoder 1024, VisualOn's 1600 samples).
struct AacEncoder {
  std::string element;  // gst_parse_launch fragment
  int priming_samples = 0;
};
AacEncoder pick_aac_encoder(int channels, const std::string& subject);
// Decodes `duration_s` seconds of the first audio stream of `path` starting
// `offset_s` + `skip_samples` (at the output rate) into it, as S16 at an
// AAC-friendly rate, mono or stereo. Where the source has no audio (before
// its start, after its end) the result holds silence, so the returned length
// is always round(duration_s * rate).
PcmAudio decode_audio(const std::string& path, double offset_s, double duration_s, int skip_samples);
// Remuxes the H.264 of `video_mp4` with `audio` encoded by `enc` into
// `out_mp4`. timescale: the tracks' clock (0: the muxer's choice, from the
// frame rate; timestamped video needs its 90 kHz kept). Throws Error(subject, ...).
void mux_with_audio(const std::string& video_mp4, const PcmAudio& audio, const AacEncoder& enc,
                    const std::string& out_mp4, const std::string& subject, unsigned timescale = 0);

// "h264", "mpeg1video", "aac", ... (ffprobe's names) from GStreamer caps.
std::string codec_name(const GstCaps* caps);
// "mp4", "mov", "mpeg", "avi", ... from a container's caps.
std::string container_name(const GstCaps* caps);

}  // namespace facebooth::media_detail
