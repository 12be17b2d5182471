// faceboothd audio: GStreamer capture to WAV and the take's remux (audio_capture.h).
#include "firmware-app/daemon/audio_capture.h"

#include <gst/gst.h>

#include <cstdlib>

#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"

namespace facebooth::daemon {

namespace {

void init_gst() {
  static const bool ok = gst_init_check(nullptr, nullptr, nullptr);
  if (!ok) throw Error("audio", "GStreamer failed to initialise");
}

std::string source_element(const std::string& spec) {
  if (spec.rfind("alsa:", 0) == 0) return "alsasrc";
  if (spec.rfind("test:", 0) == 0) return "audiotestsrc";
  throw Error("audio " + spec, "neither alsa:<device> nor test:<hz>");
}

const char* aac_encoder() {
  init_gst();
  for (const char* e : {"avenc_aac", "voaacenc", "fdkaacenc"}) {
    if (GstElementFactory* f = gst_element_factory_find(e)) {
      gst_object_unref(f);
      return e;
    }
  }
  return nullptr;
}

GstElement* launch(const std::string& desc, const std::string& subject) {
  init_gst();
  GError* err = nullptr;
  GstElement* p = gst_parse_launch(desc.c_str(), &err);
  if (err) {
    const std::string m = err->message;
    g_error_free(err);
    if (p) gst_object_unref(p);
    throw Error(subject, "cannot build the GStreamer pipeline (" + m + ")");
  }
  return p;
}

// Waits for EOS or an error; empty at EOS, else the message.
std::string wait_eos(GstElement* p, double timeout_s) {
  GstBus* bus = gst_element_get_bus(p);
  std::string out = "timed out";
  GstMessage* msg = gst_bus_timed_pop_filtered(bus, static_cast<GstClockTime>(timeout_s * GST_SECOND),
                                               static_cast<GstMessageType>(GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
  if (msg) {
    if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_EOS) {
      out.clear();
    } else {
      GError* e = nullptr;
      gst_message_parse_error(msg, &e, nullptr);
      out = e ? e->message : "error";
      if (e) g_error_free(e);
    }
    gst_message_unref(msg);
  }
  gst_object_unref(bus);
  return out;
}

void set_location(GstElement* p, const char* name, const std::string& path) {
  GstElement* e = gst_bin_get_by_name(GST_BIN(p), name);
  g_object_set(e, "location", path.c_str(), nullptr);
  gst_object_unref(e);
}

}  // namespace

void check_audio_capture(const std::string& spec) {
  init_gst();
  const std::string subject = "audio " + spec;
  for (const std::string& e : {source_element(spec), std::string("wavenc"), std::string("audioconvert")}) {
    GstElementFactory* f = gst_element_factory_find(e.c_str());
    if (!f) {
      const std::string pkg = e == "alsasrc" ? "gstreamer1.0-alsa" : "gstreamer1.0-plugins-good/base";
      throw Error(subject, "the GStreamer element " + e + " is not installed (package " + pkg + ")");
    }
    gst_object_unref(f);
  }
  if (!aac_encoder()) throw Error(subject, "no AAC encoder (avenc_aac or voaacenc) is installed");
}

AudioRecorder::AudioRecorder(const std::string& spec, const std::string& wav_path) : spec_(spec), wav_(wav_path) {
  check_audio_capture(spec);
  std::string src;
  if (spec.rfind("alsa:", 0) == 0) {
    src = "alsasrc name=src";
  } else {
    src = "audiotestsrc name=src is-live=true wave=sine volume=0.5 freq=" + spec.substr(5);
  }
  GstElement* p = launch(src + " ! queue ! audioconvert ! audioresample ! audio/x-raw,format=S16LE,channels=1,rate=48000"
                               " ! wavenc ! filesink name=sink",
                         "audio " + spec_);
  if (spec.rfind("alsa:", 0) == 0) {
    GstElement* s = gst_bin_get_by_name(GST_BIN(p), "src");
    g_object_set(s, "device", spec.substr(5).c_str(), nullptr);
    gst_object_unref(s);
  }
  set_location(p, "sink", wav_);
  pipeline_ = p;
}

AudioRecorder::~AudioRecorder() {
  if (pipeline_) {
    gst_element_set_state(static_cast<GstElement*>(pipeline_), GST_STATE_NULL);
    gst_object_unref(static_cast<GstElement*>(pipeline_));
  }
}

void AudioRecorder::start() {
  auto* p = static_cast<GstElement*>(pipeline_);
  if (gst_element_set_state(p, GST_STATE_PLAYING) == GST_STATE_CHANGE_FAILURE) {
    const std::string m = wait_eos(p, 0.1);
    throw Error("audio " + spec_, "cannot start recording (" + m + ")");
  }
  running_ = true;
}

void AudioRecorder::stop() {
  if (!running_) return;
  running_ = false;
  auto* p = static_cast<GstElement*>(pipeline_);
  gst_element_send_event(p, gst_event_new_eos());
  const std::string m = wait_eos(p, 5.0);
  gst_element_set_state(p, GST_STATE_NULL);
  if (!m.empty()) throw Error("audio " + spec_, "recording failed (" + m + ")");
}

void mux_take_audio(const std::string& video_mp4, const std::string& wav, const std::string& out_mp4) {
  const char* enc = aac_encoder();
  if (!enc) throw Error(out_mp4, "no AAC encoder (avenc_aac or voaacenc) is installed");
  AtomicFile out(out_mp4);
  GstElement* p = launch(std::string("filesrc name=v ! qtdemux name=d d.video_0 ! queue ! h264parse ! mp4mux name=m ! "
                                     "filesink name=sink  filesrc name=a ! wavparse ! audioconvert ! audioresample ! ") +
                             enc + " ! aacparse ! queue ! m.",
                         out_mp4);
  set_location(p, "v", video_mp4);
  set_location(p, "a", wav);
  set_location(p, "sink", out.temp_path());
  gst_element_set_state(p, GST_STATE_PLAYING);
  const std::string m = wait_eos(p, 120);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(p);
  if (!m.empty()) throw Error(out_mp4, "cannot add the take's audio (" + m + ")");
  out.commit();
}

}  // namespace facebooth::daemon
