// probe(): GstDiscoverer for codecs, size, rate and audio; the MP4 sample
// table for frame counts where the container has one; a demux-only counting
// pass (parsebin, no decoder) where it does not.
#include <gst/pbutils/pbutils.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <vector>

#include "pipeline/common/error.h"
#include "pipeline/media/internal.h"

namespace facebooth {

namespace media_detail {

namespace {

// Long enough for a slow SD card, short enough that a wedged file fails.
// The discoverer's clock is the wall clock: a process starved of CPU (a
// sanitizer build beside other work, a loaded machine) ran past it on small
// good clips (TSan: test_replay's timing tests, test_daemon's disk-full
// case). A file that times out is read once more, three times as long, before
// it is called corrupt: slow is not wedged.
constexpr GstClockTime kDiscoverTimeout = 20 * GST_SECOND;
constexpr GstClockTime kDiscoverRetryTimeout = 3 * kDiscoverTimeout;

std::string caps_of(GstDiscovererStreamInfo* info, std::string (*name)(const GstCaps*)) {
  GstCaps* caps = gst_discoverer_stream_info_get_caps(info);
  std::string n = name(caps);
  if (caps) gst_caps_unref(caps);
  return n;
}

}  // namespace

Inspection inspect(const std::string& path) {
  check_regular_file(path);
  ensure_gstreamer();
  GError* err = nullptr;
  GstDiscoverer* disc = nullptr;
  GstDiscovererInfo* info = nullptr;
  GstDiscovererResult result = GST_DISCOVERER_ERROR;
  for (const GstClockTime timeout : {kDiscoverTimeout, kDiscoverRetryTimeout}) {
    if (info) gst_discoverer_info_unref(info);
    if (disc) g_object_unref(disc);
    if (err) g_clear_error(&err);
    disc = gst_discoverer_new(timeout, &err);
    if (!disc) {
      std::string msg = err ? err->message : "unknown reason";
      if (err) g_error_free(err);
      throw Error(path, "cannot start GStreamer discoverer (" + msg + ")");
    }
    gchar* uri = gst_filename_to_uri(path.c_str(), nullptr);
    info = gst_discoverer_discover_uri(disc, uri, &err);
    g_free(uri);
    result = info ? gst_discoverer_info_get_result(info) : GST_DISCOVERER_ERROR;
    if (result != GST_DISCOVERER_TIMEOUT) break;
  }
  std::string why = err ? err->message : "";
  if (err) g_error_free(err);
  std::replace(why.begin(), why.end(), '\n', ' ');

  // Collect everything first, then release, then throw: no leaks on errors.
  Inspection r;
  if (info && (result == GST_DISCOVERER_OK || result == GST_DISCOVERER_MISSING_PLUGINS)) {
    GstDiscovererStreamInfo* top = gst_discoverer_info_get_stream_info(info);
    if (top && GST_IS_DISCOVERER_CONTAINER_INFO(top)) r.container = caps_of(top, container_name);
    if (top) gst_discoverer_stream_info_unref(top);
    r.duration_s = static_cast<double>(gst_discoverer_info_get_duration(info)) / GST_SECOND;

    GList* videos = gst_discoverer_info_get_video_streams(info);
    if (videos) {
      auto* v = GST_DISCOVERER_VIDEO_INFO(videos->data);
      r.has_video = true;
      r.video_is_image = gst_discoverer_video_info_is_image(v);
      r.video_codec = caps_of(GST_DISCOVERER_STREAM_INFO(v), codec_name);
      r.width = static_cast<int>(gst_discoverer_video_info_get_width(v));
      r.height = static_cast<int>(gst_discoverer_video_info_get_height(v));
      r.fps_num = static_cast<int>(gst_discoverer_video_info_get_framerate_num(v));
      r.fps_den = static_cast<int>(gst_discoverer_video_info_get_framerate_denom(v));
    }
    gst_discoverer_stream_info_list_free(videos);

    GList* audios = gst_discoverer_info_get_audio_streams(info);
    if (audios) {
      auto* a = GST_DISCOVERER_AUDIO_INFO(audios->data);
      r.has_audio = true;
      r.audio.codec = caps_of(GST_DISCOVERER_STREAM_INFO(a), codec_name);
      r.audio.sample_rate = static_cast<int>(gst_discoverer_audio_info_get_sample_rate(a));
      r.audio.channels = static_cast<int>(gst_discoverer_audio_info_get_channels(a));
      r.audio.duration_s = r.duration_s;
    }
    gst_discoverer_stream_info_list_free(audios);
  }
  if (info) gst_discoverer_info_unref(info);
  g_object_unref(disc);

  if (result == GST_DISCOVERER_OK || result == GST_DISCOVERER_MISSING_PLUGINS) {
    if (!r.has_video && !r.has_audio && result == GST_DISCOVERER_MISSING_PLUGINS)
      throw Error(path, "cannot be decoded (missing GStreamer plugin)");
    return r;
  }
  if (result == GST_DISCOVERER_TIMEOUT) throw Error(path, "truncated or corrupt (reading it timed out)");
  // GStreamer could not make sense of it. If it starts like a video
  // container it is damaged; otherwise it is something else entirely.
  if (looks_like_video_container(path))
    throw Error(path, "truncated or corrupt (" + (why.empty() ? std::string("unreadable") : why) + ")");
  throw Error(path, "not a video file (no video stream)");
}

namespace {

struct Counter {
  std::mutex mu;
  bool have_video = false, have_audio = false;
  int64_t video_packets = 0;
  GstClockTime v_first = GST_CLOCK_TIME_NONE, v_end = 0;
  GstClockTime v_first_stream = GST_CLOCK_TIME_NONE;  // v_first as stream time (the pad's segment)
  GstClockTime a_first = GST_CLOCK_TIME_NONE, a_end = 0;
  // Audio packets' durations summed: the demuxer's stamps on MPEG-PS audio
  // start before the first packet really plays; the frames' lengths do not lie.
  GstClockTime a_sum = 0;
  bool a_sum_valid = true;
  std::vector<GstClockTime> v_pts;  // for the frame intervals (decode order: sorted later)
};

struct PadCtx {
  Counter* counter;
  bool video;
};

GstPadProbeReturn on_buffer(GstPad* pad, GstPadProbeInfo* info, gpointer user) {
  auto* ctx = static_cast<PadCtx*>(user);
  GstBuffer* buf = GST_PAD_PROBE_INFO_BUFFER(info);
  if (!buf) return GST_PAD_PROBE_OK;
  std::lock_guard<std::mutex> lock(ctx->counter->mu);
  Counter& c = *ctx->counter;
  GstClockTime& first = ctx->video ? c.v_first : c.a_first;
  GstClockTime& end = ctx->video ? c.v_end : c.a_end;
  if (ctx->video) {
    ++c.video_packets;
    if (GST_CLOCK_TIME_IS_VALID(GST_BUFFER_PTS(buf))) c.v_pts.push_back(GST_BUFFER_PTS(buf));
  }
  if (!ctx->video) {
    const GstClockTime d = GST_BUFFER_DURATION(buf);
    if (GST_CLOCK_TIME_IS_VALID(d)) c.a_sum += d;
    else c.a_sum_valid = false;
  }
  const GstClockTime pts = GST_BUFFER_PTS(buf);
  if (GST_CLOCK_TIME_IS_VALID(pts)) {
    if (!GST_CLOCK_TIME_IS_VALID(first) || pts < first) {
      first = pts;
      if (ctx->video) {  // on the clock the audio decoder stamps with (audio_track.cpp)
        c.v_first_stream = pts;
        if (GstEvent* ev = gst_pad_get_sticky_event(pad, GST_EVENT_SEGMENT, 0)) {
          const GstSegment* seg = nullptr;
          gst_event_parse_segment(ev, &seg);
          if (seg && seg->format == GST_FORMAT_TIME) c.v_first_stream = gst_segment_to_stream_time(seg, GST_FORMAT_TIME, pts);
          gst_event_unref(ev);
        }
      }
    }
    const GstClockTime dur = GST_BUFFER_DURATION(buf);
    end = std::max(end, pts + (GST_CLOCK_TIME_IS_VALID(dur) ? dur : 0));
  }
  return GST_PAD_PROBE_OK;
}

void on_pad_added(GstElement* parsebin, GstPad* pad, gpointer user) {
  auto* counter = static_cast<Counter*>(user);
  GstCaps* caps = gst_pad_get_current_caps(pad);
  if (!caps) caps = gst_pad_query_caps(pad, nullptr);
  const std::string kind = gst_structure_get_name(gst_caps_get_structure(caps, 0));
  gst_caps_unref(caps);
  const bool is_video = kind.rfind("video/", 0) == 0 || kind.rfind("image/", 0) == 0;
  const bool is_audio = kind.rfind("audio/", 0) == 0;
  bool count = false;
  {
    std::lock_guard<std::mutex> lock(counter->mu);
    // Count the first stream of each kind, as ffprobe's v:0 / a:0.
    if (is_video && !counter->have_video) count = counter->have_video = true;
    else if (is_audio && !counter->have_audio) count = counter->have_audio = true;
  }
  // Every pad goes to a fakesink: an unlinked pad would stop the demuxer.
  GstElement* sink = gst_element_factory_make("fakesink", nullptr);
  g_object_set(sink, "sync", FALSE, nullptr);
  GstElement* bin = GST_ELEMENT(gst_element_get_parent(parsebin));
  gst_bin_add(GST_BIN(bin), sink);
  gst_object_unref(bin);
  gst_element_sync_state_with_parent(sink);
  GstPad* sinkpad = gst_element_get_static_pad(sink, "sink");
  gst_pad_link(pad, sinkpad);
  gst_object_unref(sinkpad);
  if (count) {
    auto* ctx = new PadCtx{counter, is_video};
    gst_pad_add_probe(pad, GST_PAD_PROBE_TYPE_BUFFER, on_buffer, ctx,
                      [](gpointer p) { delete static_cast<PadCtx*>(p); });
  }
}

double seconds(GstClockTime first, GstClockTime end) {
  if (!GST_CLOCK_TIME_IS_VALID(first) || end <= first) return 0;
  return static_cast<double>(end - first) / GST_SECOND;
}

}  // namespace

StreamCount count_streams(const std::string& path) {
  ensure_gstreamer();
  Counter counter;
  Pipeline p(gst_pipeline_new("count"));
  GstElement* src = gst_element_factory_make("filesrc", nullptr);
  GstElement* parse = gst_element_factory_make("parsebin", nullptr);
  if (!src || !parse) throw Error(path, "cannot count frames (GStreamer parsebin missing)");
  g_object_set(src, "location", path.c_str(), nullptr);
  gst_bin_add_many(GST_BIN(p.get()), src, parse, nullptr);
  gst_element_link(src, parse);
  g_signal_connect(parse, "pad-added", G_CALLBACK(on_pad_added), &counter);
  // Demuxing without decoding runs at disk speed; a minute of video is ~0.1 s.
  const std::string err = run_until_eos(p.get(), 120);
  p.reset();  // joins the streaming threads before `counter` is read
  if (!err.empty()) throw Error(path, "truncated or corrupt (" + err + ")");
  StreamCount out;
  out.video_packets = counter.video_packets;
  out.video_duration_s = seconds(counter.v_first, counter.v_end);
  if (GST_CLOCK_TIME_IS_VALID(counter.v_first_stream))
    out.video_start_s = static_cast<double>(counter.v_first_stream) / GST_SECOND;
  std::vector<GstClockTime>& pts = counter.v_pts;
  std::sort(pts.begin(), pts.end());
  // Only where every packet is stamped (MPEG-PS leaves some without), and
  // only when many intervals stray from the median: one jump is a
  // discontinuity in the stream (a joined MPEG-PS), not a variable rate.
  if (pts.size() >= 3 && static_cast<int64_t>(pts.size()) == counter.video_packets) {
    std::vector<double> d;
    for (size_t i = 1; i < pts.size(); ++i) d.push_back(static_cast<double>(pts[i] - pts[i - 1]) / GST_SECOND);
    std::vector<double> sorted = d;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    const double median = sorted[sorted.size() / 2];
    size_t off = 0;
    for (double x : d) off += irregular_intervals(std::min(x, median), std::max(x, median));
    out.video_variable_rate = off >= std::max<size_t>(2, d.size() / 50);
    for (GstClockTime t : pts) out.video_pts_us.push_back(static_cast<int64_t>((t - pts.front()) / 1000));
  }
  out.audio_duration_s = counter.a_sum_valid && counter.a_sum > 0
                             ? static_cast<double>(counter.a_sum) / GST_SECOND
                             : seconds(counter.a_first, counter.a_end);
  return out;
}

}  // namespace media_detail

VideoInfo probe(const std::string& path) {
  using namespace media_detail;
  const int64_t size = check_regular_file(path);
  // The MP4 structure check comes first: a cut-off MP4 may still half-parse.
  std::optional<Mp4Boxes> boxes;
  if (looks_like_mp4(path)) boxes = read_mp4_boxes(path, size);

  const Inspection in = inspect(path);
  if (!in.has_video) throw Error(path, "not a video file (no video stream)");
  if (in.video_is_image || (in.container.empty() && in.video_codec != "h264" && in.video_codec != "hevc" &&
                            in.video_codec.rfind("mpeg", 0) != 0))
    throw Error(path, "not a video file (a still image)");

  VideoInfo v;
  v.path = path;
  v.container = in.container.empty() ? "raw" : in.container;
  v.codec = in.video_codec;
  v.width = in.width;
  v.height = in.height;
  if (in.fps_num > 0 && in.fps_den > 0) v.fps = static_cast<double>(in.fps_num) / in.fps_den;
  if (in.has_audio) v.audio = in.audio;

  if (boxes && boxes->video && boxes->video->samples > 0) {
    v.frame_count = boxes->video->samples;
    v.duration_s = boxes->video->duration_s;
    v.variable_frame_rate = boxes->video->variable_rate;
    v.start_s = boxes->video->start_s;
    if (v.audio && boxes->audio && boxes->audio->duration_s > 0) v.audio->duration_s = boxes->audio->duration_s;
  } else {
    // No sample table (MPEG-PS, fragmented MP4, AVI without an index...):
    // count what the demuxer delivers, as ffprobe -count_packets does.
    const StreamCount c = count_streams(path);
    v.frame_count = c.video_packets;
    v.variable_frame_rate = c.video_variable_rate;
    v.start_s = c.video_start_s;
    v.duration_s = v.fps > 0 && !v.variable_frame_rate ? static_cast<double>(v.frame_count) / v.fps
                                                       : c.video_duration_s;
    if (v.audio && c.audio_duration_s > 0) v.audio->duration_s = c.audio_duration_s;
  }
  if (v.frame_count == 0) throw Error(path, "truncated or corrupt (no video frames)");
  if (v.duration_s <= 0) v.duration_s = in.duration_s;
  // Variable frame rate: GStreamer reports 0/1, or the container's nominal
  // rate (30/1 for a phone clip averaging 22); the average is the real one.
  if ((v.fps <= 0 || v.variable_frame_rate) && v.duration_s > 0)
    v.fps = static_cast<double>(v.frame_count) / v.duration_s;
  return v;
}

namespace media_detail {
bool irregular_intervals(double shortest, double longest) {
  return longest - shortest > std::max(0.0015, 0.1 * shortest);
}
}  // namespace media_detail

}  // namespace facebooth
