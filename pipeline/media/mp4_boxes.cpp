// Reads the few ISO-BMFF (MP4/MOV) boxes the media stage needs: per track the
// handler type, the media duration (mdhd) and the sample count (stsz/stz2).
// ffprobe's nb_frames for MP4 is exactly that sample count, and GstDiscoverer
// does not expose it. Only the moov box is read into memory (a few hundred KB
// even for long clips); mdat is skipped by seeking.
#include <algorithm>
#include <cstring>
#include <fstream>
#include <vector>

#include "pipeline/common/error.h"
#include "pipeline/media/internal.h"

namespace facebooth::media_detail {

namespace {

// moov of a multi-hour recording is a few MB; anything this large is corrupt.
constexpr uint64_t kMaxMoovBytes = uint64_t{256} << 20;

uint32_t be32(const unsigned char* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | uint32_t{p[3]};
}
uint64_t be64(const unsigned char* p) { return (uint64_t{be32(p)} << 32) | be32(p + 4); }

struct Span {
  const unsigned char* data;
  size_t size;
};

// Iterates the child boxes of `parent`; calls f(type, payload) for each.
// Stops silently at a malformed child: the caller then finds what it needs
// missing and falls back (counting by demuxing).
template <typename F>
void for_each_box(Span parent, F&& f) {
  size_t off = 0;
  while (off + 8 <= parent.size) {
    uint64_t size = be32(parent.data + off);
    char type[5] = {};
    std::memcpy(type, parent.data + off + 4, 4);
    size_t header = 8;
    if (size == 1) {
      if (off + 16 > parent.size) return;
      size = be64(parent.data + off + 8);
      header = 16;
    } else if (size == 0) {
      size = parent.size - off;
    }
    if (size < header || size > parent.size - off) return;
    f(std::string(type), Span{parent.data + off + header, static_cast<size_t>(size - header)});
    off += static_cast<size_t>(size);
  }
}

struct TrackBoxes {
  std::string handler;
  uint32_t timescale = 0;
  uint64_t duration = 0;
  int64_t samples = -1;
  int64_t media_time = 0;  // first edit's start in the media: AAC priming to skip
  uint64_t empty_edit = 0;  // leading empty edits (movie timescale): the track starts that late
  uint32_t min_delta = 0, max_delta = 0;  // stts sample durations, the last sample aside
  std::vector<int64_t> dts;     // stts: decode times (timescale units)
  std::vector<int64_t> ctts;    // ctts: composition offsets, per sample (empty: none)
  uint64_t max_samples = 0;     // no more times than the file has bytes (a crafted count costs nothing)
};

// Samples a table may describe: more is a corrupt count, not a video.
constexpr uint64_t kMaxSamples = uint64_t{1} << 24;

void read_stbl(Span stbl, TrackBoxes& t) {
  for_each_box(stbl, [&](const std::string& type, Span b) {
    // stsz: version/flags(4) sample_size(4) sample_count(4)
    if (type == "stsz" && b.size >= 12) t.samples = be32(b.data + 8);
    // stz2: version/flags(4) reserved(3) field_size(1) sample_count(4)
    if (type == "stz2" && b.size >= 12) t.samples = be32(b.data + 8);
    // stts: version/flags(4) entry_count(4), then (sample_count, sample_delta).
    // The very last sample's duration is often a muxer's guess: left out.
    if (type == "stts" && b.size >= 8) {
      const uint32_t n = be32(b.data + 4);
      uint64_t total = 0;
      for (uint32_t i = 0; i < n && 8 + (i + 1) * 8 <= b.size; ++i) total += be32(b.data + 8 + i * 8);
      uint64_t seen = 0;
      int64_t time = 0;
      for (uint32_t i = 0; i < n && 8 + (i + 1) * 8 <= b.size; ++i) {
        const uint32_t count = be32(b.data + 8 + i * 8), delta = be32(b.data + 12 + i * 8);
        seen += count;
        for (uint32_t k = 0; k < count && t.dts.size() < t.max_samples; ++k, time += delta) t.dts.push_back(time);
        if (count == 0 || (seen == total && count == 1 && i > 0)) continue;
        if (t.max_delta == 0 || delta < t.min_delta) t.min_delta = delta;
        if (delta > t.max_delta) t.max_delta = delta;
      }
    }
    // ctts: version/flags(4) entry_count(4), then (sample_count, offset);
    // offsets are signed in version 1 and in practice in version 0 too.
    if (type == "ctts" && b.size >= 8) {
      const uint32_t n = be32(b.data + 4);
      for (uint32_t i = 0; i < n && 8 + (i + 1) * 8 <= b.size; ++i) {
        const uint32_t count = be32(b.data + 8 + i * 8);
        const auto offset = static_cast<int32_t>(be32(b.data + 12 + i * 8));
        for (uint32_t k = 0; k < count && t.ctts.size() < t.max_samples; ++k) t.ctts.push_back(offset);
      }
    }
  });
}

// elst: version/flags(4) count(4), then (segment_duration, media_time, rate)
// entries of 12 (v0) or 20 (v1) bytes. media_time -1 is an empty edit.
void read_edts(Span edts, TrackBoxes& t) {
  for_each_box(edts, [&](const std::string& type, Span b) {
    if (type != "elst" || b.size < 8) return;
    const bool v1 = b.data[0] == 1;
    const size_t entry = v1 ? 20 : 12;
    const uint32_t n = be32(b.data + 4);
    for (uint32_t i = 0; i < n && 8 + (i + 1) * entry <= b.size; ++i) {
      const unsigned char* e = b.data + 8 + i * entry;
      const int64_t mt = v1 ? static_cast<int64_t>(be64(e + 8)) : static_cast<int32_t>(be32(e + 4));
      if (mt < 0) t.empty_edit += v1 ? be64(e) : be32(e);
      if (mt >= 0) {
        t.media_time = mt;
        return;
      }
    }
  });
}

TrackBoxes read_trak(Span trak, uint64_t max_samples) {
  TrackBoxes t;
  t.max_samples = max_samples;
  for_each_box(trak, [&](const std::string& type, Span mdia) {
    if (type == "edts") read_edts(mdia, t);
    if (type != "mdia") return;
    for_each_box(mdia, [&](const std::string& ctype, Span b) {
      if (ctype == "mdhd" && b.size >= 24) {
        if (b.data[0] == 1 && b.size >= 32) {  // version 1: 64-bit times
          t.timescale = be32(b.data + 20);
          t.duration = be64(b.data + 24);
        } else {
          t.timescale = be32(b.data + 12);
          t.duration = be32(b.data + 16);
        }
      } else if (ctype == "hdlr" && b.size >= 12) {
        t.handler.assign(reinterpret_cast<const char*>(b.data + 8), 4);
      } else if (ctype == "minf") {
        for_each_box(b, [&](const std::string& mtype, Span stbl) {
          if (mtype == "stbl") read_stbl(stbl, t);
        });
      }
    });
  });
  return t;
}

}  // namespace

Mp4Boxes read_mp4_boxes(const std::string& path, int64_t file_size) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, "cannot open for reading");
  const auto total = static_cast<uint64_t>(file_size);
  std::vector<unsigned char> moov;
  bool have_moov = false, have_mdat = false;
  uint64_t off = 0;
  while (off + 8 <= total) {
    unsigned char h[16];
    in.seekg(static_cast<std::streamoff>(off));
    in.read(reinterpret_cast<char*>(h), 8);
    if (!in) break;
    uint64_t size = be32(h);
    const std::string type(reinterpret_cast<char*>(h + 4), 4);
    uint64_t header = 8;
    if (size == 1) {
      in.read(reinterpret_cast<char*>(h + 8), 8);
      if (!in) throw Error(path, "truncated or corrupt (" + type + " box header cut off)");
      size = be64(h + 8);
      header = 16;
    } else if (size == 0) {
      size = total - off;  // "to the end of the file", legal for the last box
    }
    if (size < header) throw Error(path, "truncated or corrupt (bad size of " + type + " box)");
    // The structural sign of a cut-off download or an interrupted copy.
    if (size > total - off)
      throw Error(path, "truncated or corrupt (" + type + " box needs " + std::to_string(off + size) +
                            " bytes, file has " + std::to_string(total) + ")");
    if (type == "mdat") have_mdat = true;
    if (type == "moov" && !have_moov) {
      if (size - header > kMaxMoovBytes) throw Error(path, "truncated or corrupt (moov box too large)");
      moov.resize(static_cast<size_t>(size - header));
      in.read(reinterpret_cast<char*>(moov.data()), static_cast<std::streamsize>(moov.size()));
      if (!in) throw Error(path, "truncated or corrupt (moov box unreadable)");
      have_moov = true;
    }
    off += size;
  }
  if (!have_moov)
    throw Error(path, std::string("truncated or corrupt (no moov box") +
                          (have_mdat ? ": the recording was not finished)" : ")"));

  Mp4Boxes out;
  uint32_t movie_timescale = 0;  // mvhd: the clock of the edit lists' durations
  for_each_box(Span{moov.data(), moov.size()}, [&](const std::string& type, Span b) {
    if (type == "mvhd" && b.size >= 24) movie_timescale = be32(b.data + (b.data[0] == 1 ? 20 : 12));
  });
  for_each_box(Span{moov.data(), moov.size()}, [&](const std::string& type, Span trak) {
    if (type != "trak") return;
    const TrackBoxes t = read_trak(trak, std::min<uint64_t>(kMaxSamples, total));
    if (t.samples < 0) return;
    Mp4Track track;
    track.samples = t.samples;
    track.duration_s = t.timescale ? static_cast<double>(t.duration) / t.timescale : 0.0;
    if (t.timescale && t.max_delta)
      track.variable_rate = irregular_intervals(static_cast<double>(t.min_delta) / t.timescale,
                                                static_cast<double>(t.max_delta) / t.timescale);
    if (t.handler == "vide" && t.timescale && !t.dts.empty()) {
      // Presentation times = decode time + composition offset, in display order, from the first.
      std::vector<int64_t> pts = t.dts;
      for (size_t i = 0; i < pts.size() && i < t.ctts.size(); ++i) pts[i] += t.ctts[i];
      std::sort(pts.begin(), pts.end());
      // On the file's clock (what a demuxer stamps, audio alike): the empty
      // edit's delay, then the first frame's time past the edit's start.
      const double delay = movie_timescale ? static_cast<double>(t.empty_edit) / movie_timescale : 0.0;
      track.start_s = std::max(0.0, delay + static_cast<double>(pts.front() - t.media_time) / t.timescale);
      for (int64_t v : pts)
        track.pts_us.push_back(static_cast<int64_t>(  // in double, clamped: no overflow for absurd times
            std::min(9e18, static_cast<double>(v - pts.front()) * 1e6 / static_cast<double>(t.timescale))));
    }
    if (t.handler == "vide" && !out.video) out.video = track;
    if (t.handler == "soun" && !out.audio) {
      // Audio's edit skips the encoder's priming samples, which players never
      // play (ffprobe reports the same). Video's edit instead compensates the
      // B-frame reorder delay and does not shorten the track.
      if (t.timescale && t.media_time > 0 && static_cast<uint64_t>(t.media_time) < t.duration)
        track.duration_s = static_cast<double>(t.duration - static_cast<uint64_t>(t.media_time)) / t.timescale;
      out.audio = track;
    }
  });
  return out;
}

}  // namespace facebooth::media_detail
