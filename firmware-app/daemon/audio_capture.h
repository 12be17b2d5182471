// faceboothd: sound recorded with a take (the dubbing booth's microphone).
//
// Contract:
// - AudioRecorder(spec, wav) builds a GStreamer pipeline for the config's
//   audio.capture ("alsa:<device>" -> alsasrc device=<device>; "test:<hz>" ->
//   a live audiotestsrc sine, for tests and demos) into a 48 kHz mono S16 WAV.
//   The constructor checks the elements exist (Error "audio alsa:hw:1: the
//   GStreamer element alsasrc is not installed (package gstreamer1.0-alsa)").
//   start() sets it PLAYING (the daemon calls it when the take's first frame
//   arrives, so sound and picture start together within the source's latency,
//   ~10–40 ms for ALSA); stop() sends EOS, waits (≤ 5 s) for the WAV header to
//   be finalised and returns; an error on the bus (device gone) makes stop()
//   throw Error("audio <spec>: <problem>").
// - mux_take_audio(video, wav, out) puts the take's H.264 (copied, not
//   re-encoded) and the WAV (encoded to AAC) into `out`, atomically. Cost:
//   ~0.1–0.3 s for a 10 s take.
// Threads: one recorder per take, owned by the recording thread.
#pragma once

#include <string>

namespace facebooth::daemon {

class AudioRecorder {
 public:
  AudioRecorder(const std::string& spec, const std::string& wav_path);
  ~AudioRecorder();
  AudioRecorder(const AudioRecorder&) = delete;
  AudioRecorder& operator=(const AudioRecorder&) = delete;

  void start();
  void stop();

 private:
  std::string spec_, wav_;
  void* pipeline_ = nullptr;  // GstElement*, kept out of the header
  bool running_ = false;
};

void mux_take_audio(const std::string& video_mp4, const std::string& wav, const std::string& out_mp4);

// Throws the same Error as AudioRecorder's constructor when `spec`'s elements
// are missing (checked at start-up, before the first take).
void check_audio_capture(const std::string& spec);

}  // namespace facebooth::daemon
