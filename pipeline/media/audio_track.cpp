// The audio half of VideoWriter: decode a window of a file's audio to PCM
// (sample-exact, so that the cut and the sync do not depend on where the
// source's packets happen to fall), then mux it, encoded to AAC, beside the
// already-encoded H.264.
#include <gst/app/gstappsink.h>
#include <gst/app/gstappsrc.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>

#include "pipeline/common/error.h"
#include "pipeline/media/internal.h"

namespace facebooth::media_detail {

AudioInfo audio_source_info(const std::string& path) {
  const Inspection in = inspect(path);
  if (!in.has_audio) throw Error(path, "no audio stream to take the output's audio from");
  AudioInfo a = in.audio;
  // The discoverer's duration is a bitrate estimate for some containers
  // (MPEG-PS); the offset check needs the real one.
  if (looks_like_mp4(path)) {
    const Mp4Boxes boxes = read_mp4_boxes(path, check_regular_file(path));
    if (boxes.audio && boxes.audio->duration_s > 0) a.duration_s = boxes.audio->duration_s;
  } else if (in.container != "wav") {
    const StreamCount c = count_streams(path);
    if (c.audio_duration_s > 0) a.duration_s = c.audio_duration_s;
  }
  return a;
}

namespace {

// Rates every AAC encoder and player accepts; anything else is resampled.
int aac_rate(int rate) {
  for (const int r : {8000, 11025, 12000, 16000, 22050, 24000, 32000, 44100, 48000})
    if (r == rate) return rate;
  return 48000;
}

struct DecodeCtx {
  std::mutex mu;
  GstElement* appsink = nullptr;  // the chain for the first audio pad
  bool linked_audio = false;
  int rate = 0, channels = 0;
};

void link_to_fakesink(GstBin* bin, GstPad* pad) {
  GstElement* sink = gst_element_factory_make("fakesink", nullptr);
  g_object_set(sink, "sync", FALSE, "async", FALSE, nullptr);
  gst_bin_add(bin, sink);
  gst_element_sync_state_with_parent(sink);
  GstPad* sp = gst_element_get_static_pad(sink, "sink");
  gst_pad_link(pad, sp);
  gst_object_unref(sp);
}

// decodebin's raw audio pad -> audioconvert ! audioresample ! caps ! appsink.
void on_decoded_pad(GstElement* decodebin, GstPad* pad, gpointer user) {
  auto* ctx = static_cast<DecodeCtx*>(user);
  GstBin* bin = GST_BIN(gst_element_get_parent(decodebin));
  GstElement* conv = gst_element_factory_make("audioconvert", nullptr);
  GstElement* res = gst_element_factory_make("audioresample", nullptr);
  GstElement* filt = gst_element_factory_make("capsfilter", nullptr);
  GstCaps* caps = gst_caps_new_simple("audio/x-raw", "format", G_TYPE_STRING, "S16LE", "layout", G_TYPE_STRING,
                                      "interleaved", "rate", G_TYPE_INT, ctx->rate, "channels", G_TYPE_INT,
                                      ctx->channels, nullptr);
  g_object_set(filt, "caps", caps, nullptr);
  gst_caps_unref(caps);
  gst_bin_add_many(bin, conv, res, filt, ctx->appsink, nullptr);
  gst_element_link_many(conv, res, filt, ctx->appsink, nullptr);
  for (GstElement* e : {ctx->appsink, filt, res, conv}) gst_element_sync_state_with_parent(e);
  GstPad* sp = gst_element_get_static_pad(conv, "sink");
  gst_pad_link(pad, sp);
  gst_object_unref(sp);
  gst_object_unref(bin);
}

// parsebin's elementary streams: the first audio one is decoded, the rest
// (video above all) only demuxed into a fakesink, never decoded.
void on_parsed_pad(GstElement* parsebin, GstPad* pad, gpointer user) {
  auto* ctx = static_cast<DecodeCtx*>(user);
  GstCaps* caps = gst_pad_get_current_caps(pad);
  if (!caps) caps = gst_pad_query_caps(pad, nullptr);
  const bool audio = std::strncmp(gst_structure_get_name(gst_caps_get_structure(caps, 0)), "audio/", 6) == 0;
  gst_caps_unref(caps);
  GstBin* bin = GST_BIN(gst_element_get_parent(parsebin));
  bool take = false;
  {
    std::lock_guard<std::mutex> lock(ctx->mu);
    if (audio && !ctx->linked_audio) take = ctx->linked_audio = true;
  }
  if (take) {
    GstElement* dec = gst_element_factory_make("decodebin", nullptr);
    g_signal_connect(dec, "pad-added", G_CALLBACK(on_decoded_pad), ctx);
    gst_bin_add(bin, dec);
    gst_element_sync_state_with_parent(dec);
    GstPad* sp = gst_element_get_static_pad(dec, "sink");
    gst_pad_link(pad, sp);
    gst_object_unref(sp);
  } else {
    link_to_fakesink(bin, pad);
  }
  gst_object_unref(bin);
}

}  // namespace

PcmAudio decode_audio(const std::string& path, double offset_s, double duration_s, int skip_samples) {
  const AudioInfo src = audio_source_info(path);
  PcmAudio out;
  out.rate = aac_rate(src.sample_rate);
  out.channels = std::clamp(src.channels, 1, 2);
  offset_s += static_cast<double>(skip_samples) / out.rate;
  const auto total = static_cast<int64_t>(std::llround(duration_s * out.rate));
  out.samples.assign(static_cast<size_t>(total * out.channels), 0);  // silence where the source has none

  DecodeCtx ctx;
  ctx.rate = out.rate;
  ctx.channels = out.channels;
  Pipeline p(gst_pipeline_new("audio-decode"));
  GstElement* filesrc = gst_element_factory_make("filesrc", nullptr);
  GstElement* parse = gst_element_factory_make("parsebin", nullptr);
  ctx.appsink = gst_element_factory_make("appsink", nullptr);
  if (!filesrc || !parse || !ctx.appsink) throw Error(path, "cannot decode audio (GStreamer elements missing)");
  // Pull mode, as fast as the decoder goes; the queue bounds memory.
  g_object_set(ctx.appsink, "sync", FALSE, "max-buffers", 64, nullptr);
  gst_object_ref_sink(ctx.appsink);  // keep it alive until on_decoded_pad adds it
  g_object_set(filesrc, "location", path.c_str(), nullptr);
  gst_bin_add_many(GST_BIN(p.get()), filesrc, parse, nullptr);
  gst_element_link(filesrc, parse);
  g_signal_connect(parse, "pad-added", G_CALLBACK(on_parsed_pad), &ctx);
  ElementPtr sink_ref(ctx.appsink);

  if (gst_element_set_state(p.get(), GST_STATE_PLAYING) == GST_STATE_CHANGE_FAILURE)
    throw Error(path, "cannot decode audio (" + pending_error(p.get()) + ")");
  GstBus* bus_raw = gst_element_get_bus(p.get());
  const GstPtr<GstBus> bus(bus_raw);
  const int ch = out.channels;
  int64_t write_pos = 0;  // next output frame if the source is contiguous
  bool first = true;
  // Generous: the decoder is never slower than this per 100 ms slice.
  constexpr int kIdleSlices = 300;
  int idle = 0;
  while (write_pos < total) {
    // The appsink joins the pipeline only once parsebin and decodebin have
    // found the audio; until then pulling returns at once (and appsink's
    // is_eos() says true), so poll, and take the end from the bus: appsink
    // posts EOS only after its last sample was pulled.
    GstSample* sample = gst_app_sink_try_pull_sample(GST_APP_SINK(ctx.appsink), GST_SECOND / 10);
    if (!sample) {
      if (GstMessage* msg = gst_bus_pop_filtered(bus_raw, static_cast<GstMessageType>(GST_MESSAGE_ERROR | GST_MESSAGE_EOS))) {
        const bool eos = GST_MESSAGE_TYPE(msg) == GST_MESSAGE_EOS;
        const std::string err = eos ? "" : error_text(msg);
        gst_message_unref(msg);
        bool linked;
        {
          std::lock_guard<std::mutex> lock(ctx.mu);
          linked = ctx.linked_audio;
        }
        if (!linked) throw Error(path, "no audio stream to take the output's audio from");
        if (!eos) throw Error(path, "cannot decode audio (" + err + ")");
        break;  // the source ran out: the rest stays silent
      }
      if (++idle > kIdleSlices) throw Error(path, "cannot decode audio (timed out)");
      g_usleep(G_USEC_PER_SEC / 1000);
      continue;
    }
    idle = 0;
    GstBuffer* buf = gst_sample_get_buffer(sample);
    const GstSegment* seg = gst_sample_get_segment(sample);
    GstMapInfo map;
    if (buf && gst_buffer_map(buf, &map, GST_MAP_READ)) {
      const auto n = static_cast<int64_t>(map.size / (sizeof(int16_t) * static_cast<size_t>(ch)));
      int64_t pos = write_pos;
      const GstClockTime pts = GST_BUFFER_PTS(buf);
      if (GST_CLOCK_TIME_IS_VALID(pts) && seg) {
        const double t = static_cast<double>(gst_segment_to_stream_time(seg, GST_FORMAT_TIME, pts)) / GST_SECOND;
        const auto stamped = static_cast<int64_t>(std::llround((t - offset_s) * out.rate));
        // Trust the stamps at the start and after a real gap (> 10 ms);
        // otherwise run contiguously, so rounding never clicks.
        if (first || std::llabs(stamped - write_pos) > out.rate / 100) pos = stamped;
      }
      first = false;
      const auto* s = reinterpret_cast<const int16_t*>(map.data);
      const int64_t from = std::max<int64_t>(0, -pos);
      const int64_t to = std::min<int64_t>(n, total - pos);
      if (to > from)
        std::memcpy(out.samples.data() + (pos + from) * ch, s + from * ch,
                    static_cast<size_t>((to - from) * ch) * sizeof(int16_t));
      write_pos = pos + n;
      gst_buffer_unmap(buf, &map);
    }
    gst_sample_unref(sample);
  }
  return out;
}

AacEncoder pick_aac_encoder(int channels, const std::string& subject) {
  // FFmpeg's AAC encoder (gstreamer1.0-libav) is the better one; VisualOn's
  // (gstreamer1.0-plugins-bad) is the fallback.
  const std::string bitrate = " bitrate=" + std::to_string(std::clamp(channels, 1, 2) * 96000);
  for (const auto& [name, priming] : {std::pair{"avenc_aac", 1024}, std::pair{"voaacenc", 1600}}) {
    if (GstElementFactory* f = gst_element_factory_find(name)) {
      gst_object_unref(f);
      return {name + bitrate, priming};
    }
  }
  throw Error(subject, "no AAC encoder (install gstreamer1.0-libav)");
}

void mux_with_audio(const std::string& video_mp4, const PcmAudio& audio, const AacEncoder& enc,
                    const std::string& out_mp4, const std::string& subject, unsigned timescale) {
  Pipeline p = launch(
      "filesrc name=vsrc ! qtdemux name=demux demux.video_0 ! queue ! h264parse ! mp4mux name=mux" +
          (timescale ? " trak-timescale=" + std::to_string(timescale) : std::string()) + " ! "
      "filesink name=out "
      "appsrc name=asrc format=time is-live=false block=false max-bytes=0 ! audioconvert ! " +
          enc.element + " ! aacparse ! queue ! mux.",
      subject);
  g_object_set(p.by_name("vsrc"), "location", video_mp4.c_str(), nullptr);
  g_object_set(p.by_name("out"), "location", out_mp4.c_str(), nullptr);
  GstElement* asrc = p.by_name("asrc");
  GstCaps* caps = gst_caps_new_simple("audio/x-raw", "format", G_TYPE_STRING, "S16LE", "layout", G_TYPE_STRING,
                                      "interleaved", "rate", G_TYPE_INT, audio.rate, "channels", G_TYPE_INT,
                                      audio.channels, "channel-mask", GST_TYPE_BITMASK,
                                      static_cast<guint64>(audio.channels == 2 ? 0x3 : 0x0), nullptr);
  g_object_set(asrc, "caps", caps, nullptr);
  gst_caps_unref(caps);

  // appsrc accepts data once started (READY -> PAUSED).
  if (gst_element_set_state(p.get(), GST_STATE_PAUSED) == GST_STATE_CHANGE_FAILURE)
    throw Error(subject, "cannot mux audio (" + pending_error(p.get()) + ")");
  // All of it is queued up front (max-bytes=0): the PCM is in memory already,
  // and a blocking push could never return if the muxer failed.
  const int64_t frames = static_cast<int64_t>(audio.samples.size()) / audio.channels;
  constexpr int64_t kChunk = 4096;
  for (int64_t f = 0; f < frames; f += kChunk) {
    const int64_t n = std::min(kChunk, frames - f);
    const size_t bytes = static_cast<size_t>(n * audio.channels) * sizeof(int16_t);
    GstBuffer* buf = gst_buffer_new_allocate(nullptr, bytes, nullptr);
    gst_buffer_fill(buf, 0, audio.samples.data() + f * audio.channels, bytes);
    GST_BUFFER_PTS(buf) = gst_util_uint64_scale(static_cast<guint64>(f), GST_SECOND, static_cast<guint64>(audio.rate));
    GST_BUFFER_DURATION(buf) =
        gst_util_uint64_scale(static_cast<guint64>(f + n), GST_SECOND, static_cast<guint64>(audio.rate)) -
        GST_BUFFER_PTS(buf);
    if (gst_app_src_push_buffer(GST_APP_SRC(asrc), buf) != GST_FLOW_OK)
      throw Error(subject, "cannot mux audio (audio source refused data)");
  }
  gst_app_src_end_of_stream(GST_APP_SRC(asrc));
  const std::string err = run_until_eos(p.get(), 300);
  if (!err.empty()) throw Error(subject, "cannot mux audio (" + err + ")");
}

}  // namespace facebooth::media_detail
