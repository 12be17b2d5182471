// GStreamer plumbing and file checks shared by the media stage (see internal.h).
#include <algorithm>
#include <array>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "pipeline/common/error.h"
#include "pipeline/media/internal.h"

namespace facebooth::media_detail {

namespace fs = std::filesystem;

void ensure_gstreamer() {
  GError* err = nullptr;
  // gst_init_check is idempotent and internally locked.
  if (!gst_init_check(nullptr, nullptr, &err)) {
    std::string msg = err ? err->message : "unknown reason";
    if (err) g_error_free(err);
    throw Error("GStreamer", "cannot initialise: " + msg);
  }
}

GstElement* Pipeline::by_name(const char* name) const {
  GstElement* e = gst_bin_get_by_name(GST_BIN(p_), name);
  // The pipeline keeps its own reference for as long as it lives; callers
  // use the element only while the Pipeline exists.
  if (e) gst_object_unref(e);
  return e;
}

void Pipeline::reset() {
  if (p_) {
    gst_element_set_state(p_, GST_STATE_NULL);
    gst_object_unref(p_);
    p_ = nullptr;
  }
}

Pipeline launch(const std::string& description, const std::string& subject) {
  ensure_gstreamer();
  GError* err = nullptr;
  GstElement* p = gst_parse_launch(description.c_str(), &err);
  if (err) {
    std::string msg = err->message;
    g_error_free(err);
    if (p) gst_object_unref(p);
    throw Error(subject, "cannot build GStreamer pipeline (" + msg + ")");
  }
  return Pipeline(p);
}

std::string error_text(GstMessage* msg) {
  GError* err = nullptr;
  gchar* debug = nullptr;
  gst_message_parse_error(msg, &err, &debug);
  std::string text = err ? err->message : "unknown error";
  if (err) g_error_free(err);
  g_free(debug);
  std::replace(text.begin(), text.end(), '\n', ' ');
  return text.empty() ? "unknown error" : text;
}

std::string run_until_eos(GstElement* pipeline, double timeout_s) {
  if (gst_element_set_state(pipeline, GST_STATE_PLAYING) == GST_STATE_CHANGE_FAILURE) {
    std::string e = pending_error(pipeline);
    return e.empty() ? "pipeline refused to start" : e;
  }
  GstBus* bus = gst_element_get_bus(pipeline);
  const auto timeout = static_cast<GstClockTime>(timeout_s * GST_SECOND);
  GstMessage* msg = gst_bus_timed_pop_filtered(
      bus, timeout, static_cast<GstMessageType>(GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
  std::string result;
  if (!msg) {
    result = "timed out";
  } else {
    if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR) result = error_text(msg);
    gst_message_unref(msg);
  }
  gst_object_unref(bus);
  return result;
}

std::string pending_error(GstElement* pipeline) {
  GstBus* bus = gst_element_get_bus(pipeline);
  GstMessage* msg = gst_bus_pop_filtered(bus, GST_MESSAGE_ERROR);
  std::string result;
  if (msg) {
    result = error_text(msg);
    gst_message_unref(msg);
  }
  gst_object_unref(bus);
  return result;
}

int64_t check_regular_file(const std::string& path) {
  std::error_code ec;
  const auto st = fs::status(path, ec);
  if (ec || !fs::exists(st)) throw Error(path, "file does not exist");
  if (fs::is_directory(st)) throw Error(path, "is a directory, not a file");
  const auto size = fs::file_size(path, ec);
  if (ec) throw Error(path, "cannot read (" + ec.message() + ")");
  if (size == 0) throw Error(path, "empty file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, "cannot open for reading (permission denied?)");
  return static_cast<int64_t>(size);
}

namespace {
std::array<unsigned char, 512> head_bytes(const std::string& path) {
  std::array<unsigned char, 512> b{};
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(b.data()), static_cast<std::streamsize>(b.size()));
  return b;
}
bool at(const std::array<unsigned char, 512>& b, size_t off, const char* s) {
  return std::memcmp(b.data() + off, s, std::strlen(s)) == 0;
}
}  // namespace

bool looks_like_mp4(const std::string& path) {
  const auto b = head_bytes(path);
  // ISO BMFF: every file starts with a box; players accept ftyp, or (old
  // QuickTime) moov/mdat/wide/free first.
  return at(b, 4, "ftyp") || at(b, 4, "moov") || at(b, 4, "mdat") || at(b, 4, "wide") ||
         at(b, 4, "free");
}

bool looks_like_video_container(const std::string& path) {
  const auto b = head_bytes(path);
  if (looks_like_mp4(path)) return true;
  if (b[0] == 0 && b[1] == 0 && b[2] == 1 && (b[3] == 0xBA || b[3] == 0xB3)) return true;  // MPEG-PS / ES
  if (at(b, 0, "RIFF") && at(b, 8, "AVI ")) return true;
  if (b[0] == 0x1A && b[1] == 0x45 && b[2] == 0xDF && b[3] == 0xA3) return true;  // Matroska/WebM
  if (b[0] == 0x47 && b[188] == 0x47 && b[376] == 0x47) return true;  // MPEG-TS: sync byte every packet
  if (at(b, 0, "FLV") || at(b, 0, "OggS")) return true;
  return false;
}

std::string codec_name(const GstCaps* caps) {
  if (!caps || gst_caps_get_size(caps) == 0) return "unknown";
  const GstStructure* s = gst_caps_get_structure(caps, 0);
  const std::string name = gst_structure_get_name(s);
  int v = 0, layer = 0;
  if (name == "video/x-h264") return "h264";
  if (name == "video/x-h265") return "hevc";
  if (name == "video/mpeg") {
    gst_structure_get_int(s, "mpegversion", &v);
    return v == 1 ? "mpeg1video" : v == 2 ? "mpeg2video" : v == 4 ? "mpeg4" : "mpegvideo";
  }
  if (name == "image/jpeg") return "mjpeg";
  if (name == "video/x-vp8") return "vp8";
  if (name == "video/x-vp9") return "vp9";
  if (name == "video/x-av1") return "av1";
  if (name == "video/x-theora") return "theora";
  if (name == "video/x-raw") return "rawvideo";
  if (name == "audio/mpeg") {
    gst_structure_get_int(s, "mpegversion", &v);
    if (v == 2 || v == 4) return "aac";
    gst_structure_get_int(s, "layer", &layer);
    return layer == 2 ? "mp2" : layer == 3 ? "mp3" : "mp1";
  }
  if (name == "audio/x-raw") {
    const char* f = gst_structure_get_string(s, "format");
    std::string fmt = f ? f : "";
    std::transform(fmt.begin(), fmt.end(), fmt.begin(), [](unsigned char c) { return std::tolower(c); });
    return fmt.empty() ? "pcm" : "pcm_" + fmt;
  }
  if (name == "audio/x-wav") return "pcm";  // GstDiscoverer reports WAV's stream so
  if (name == "audio/x-opus") return "opus";
  if (name == "audio/x-vorbis") return "vorbis";
  if (name == "audio/x-flac") return "flac";
  if (name == "audio/x-ac3") return "ac3";
  if (name == "audio/x-alaw") return "pcm_alaw";
  if (name == "audio/x-mulaw") return "pcm_mulaw";
  return name;  // unknown to us: GStreamer's media type says what it is
}

std::string container_name(const GstCaps* caps) {
  if (!caps || gst_caps_get_size(caps) == 0) return "";
  const GstStructure* s = gst_caps_get_structure(caps, 0);
  const std::string name = gst_structure_get_name(s);
  if (name == "video/quicktime") {
    const char* variant = gst_structure_get_string(s, "variant");
    return variant && std::strcmp(variant, "apple") == 0 ? "mov" : "mp4";
  }
  if (name == "video/mpeg") return "mpeg";  // systemstream=true: program stream
  if (name == "video/mpegts") return "mpegts";
  if (name == "video/x-msvideo") return "avi";
  if (name == "video/x-matroska") return "matroska";
  if (name == "video/webm") return "webm";
  if (name == "application/ogg") return "ogg";
  if (name == "video/x-flv") return "flv";
  if (name == "audio/x-wav") return "wav";
  return name;
}

}  // namespace facebooth::media_detail
