// fuzz/make_seeds OUT_DIR: writes each target's seed corpus, OUT_DIR/<target>/seed-<n>,
// from what the project itself writes (a tiny model saved by FaceModel::save,
// a track by Track::save, a job record by save_job, a clip by VideoWriter) and
// from the documented examples (systemd/faceboothd.toml, the spec grammar).
// Nothing from ../shared.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "firmware-app/daemon/job.h"
#include "fuzz/tiny_model.h"
#include "pipeline/media/media.h"
#include "pipeline/track/track.h"

using namespace facebooth;
namespace fs = std::filesystem;

namespace {

fs::path out_root;
int written = 0;

void seed(const std::string& target, const std::string& bytes) {
  const fs::path dir = out_root / target;
  fs::create_directories(dir);
  int n = 0;
  while (fs::exists(dir / ("seed-" + std::to_string(n)))) ++n;
  std::ofstream(dir / ("seed-" + std::to_string(n)), std::ios::binary) << bytes;
  ++written;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string part(const std::string& s) {  // <u16 length><bytes> (fuzz_util.h take_part)
  std::string out;
  out += static_cast<char>(s.size() & 0xff);
  out += static_cast<char>((s.size() >> 8) & 0xff);
  return out + s;
}

std::string box(const std::string& type, const std::string& payload) {
  const uint32_t n = static_cast<uint32_t>(8 + payload.size());
  std::string b = {static_cast<char>(n >> 24), static_cast<char>(n >> 16), static_cast<char>(n >> 8), static_cast<char>(n)};
  return b + type + payload;
}
std::string be32(uint32_t v) {
  return {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8), static_cast<char>(v)};
}
std::string be64(uint64_t v) { return be32(static_cast<uint32_t>(v >> 32)) + be32(static_cast<uint32_t>(v)); }

std::string trak(const std::string& handler, uint32_t timescale, uint32_t duration, uint32_t samples, bool v1,
                 bool stz2) {
  const std::string mdhd = v1 ? box("mdhd", std::string("\1\0\0\0", 4) + be64(0) + be64(0) + be32(timescale) + be64(duration) + be32(0))
                              : box("mdhd", std::string(4, '\0') + be32(0) + be32(0) + be32(timescale) + be32(duration) + be32(0));
  const std::string hdlr = box("hdlr", std::string(8, '\0') + handler + std::string(12, '\0') + std::string("x\0", 2));
  const std::string sz = stz2 ? box("stz2", std::string(7, '\0') + "\x10" + be32(samples))
                              : box("stsz", std::string(4, '\0') + be32(0) + be32(samples));
  const std::string elst = v1 ? box("elst", std::string("\1\0\0\0", 4) + be32(2) + be64(0) + be64(~uint64_t{0}) + be32(0x10000) +
                                               be64(duration) + be64(1024) + be32(0x10000))
                              : box("elst", std::string(4, '\0') + be32(1) + be32(duration) + be32(1024) + be32(0x10000));
  return box("trak", box("edts", elst) + box("mdia", mdhd + hdlr + box("minf", box("stbl", sz))));
}

// A protobuf canonical_mesh: field 1 { field 3 packed floats (x y z u v) x n, field 4 packed indices }.
std::string varint(uint64_t v) {
  std::string s;
  while (v >= 0x80) {
    s += static_cast<char>((v & 0x7f) | 0x80);
    v >>= 7;
  }
  return s + static_cast<char>(v);
}
std::string mesh_pb(int n) {
  std::string floats, idx;
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 5; ++c) {
      const float f = static_cast<float>(i % 17) * 0.1f + static_cast<float>(c);
      floats.append(reinterpret_cast<const char*>(&f), 4);
    }
  for (int i = 0; i + 2 < n; ++i) idx += varint(static_cast<uint64_t>(i)) + varint(static_cast<uint64_t>(i + 1)) + varint(static_cast<uint64_t>(i + 2));
  const std::string mesh = "\x1a" + varint(floats.size()) + floats + "\x22" + varint(idx.size()) + idx;
  return "\x0a" + varint(mesh.size()) + mesh;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_seeds OUT_DIR\n");
    return 2;
  }
  out_root = argv[1];
  const fs::path tmp = out_root / ".work";
  fs::create_directories(tmp);
  const fs::path source_dir = FACEBOOTH_SOURCE_DIR;

  // Model file: the whole file (byte 0 even) and the payload alone (odd).
  const FaceModel& model = fuzz::tiny_model();
  model.save((tmp / "tiny.fbm").string());
  const std::string fbm = slurp(tmp / "tiny.fbm");
  seed("fuzz_model_file", std::string(1, '\0') + fbm);
  seed("fuzz_model_file", std::string(1, '\1') + fbm.substr(28));
  seed("fuzz_model_file", std::string(1, '\0') + fbm.substr(0, 40));

  // Track file, with and without the model check.
  Track t;
  t.model_hash = model.hash();
  t.video = "/tmp/clip.mp4";
  t.width = 64;
  t.height = 48;
  t.fps = 30;
  t.identity = model.mean_weights(Attribute::Identity);
  for (int i = 0; i < 3; ++i) {
    FaceState s;
    s.tracked = i != 1;
    s.detected = i == 0;
    s.keyframe = i == 2;
    s.confidence = 0.9f;
    s.expr = model.mean_weights(Attribute::Expression);
    s.vis = model.mean_weights(Attribute::Viseme);
    s.pose.s = 4;
    s.pose.t = {32, 24};
    for (int k = 0; k < kNumLandmarks; ++k) s.landmarks.pt[static_cast<size_t>(k)] = {10.f + k % 10, 10.f + static_cast<float>(k / 10)};
    t.frames.push_back(s);
    t.pts_us.push_back(i * 33333);
  }
  t.save((tmp / "target.json").string());
  const std::string track = slurp(tmp / "target.json");
  seed("fuzz_track_file", "\1" + track);
  seed("fuzz_track_file", std::string(1, '\0') + track);

  // Key frames.
  std::string pts;
  for (int k = 0; k < kNumLandmarks; ++k) pts += std::string(k ? "," : "") + "[" + std::to_string(100 + k) + ".5," + std::to_string(80 + k) + "]";
  seed("fuzz_keyframes", R"({"keyframes":[{"frame":0,"landmarks":[)" + pts + R"(]},{"frame":12,"landmarks":[)" + pts + "]}]}");
  seed("fuzz_keyframes", R"({"keyframes":[]})");

  // Config: the shipped one and a small one with every table.
  seed("fuzz_config", slurp(source_dir / "systemd/faceboothd.toml"));
  seed("fuzz_config", R"([camera]
spec = "file:/tmp/clip.mp4?pace=fast"
timeout_s = 2.5
[trigger]
spec = "script:/tmp/events.txt"
[led]
spec = "gpio:gpiochip0:18?blink_ms=100"
[targets]
folders = ["/var/lib/facebooth/targets/a", "/var/lib/facebooth/targets/b"]
active = "b"
[take]
length_s = 4
track_queue_frames = 30
[paths]
output = "/tmp/out"
state = "/tmp/state"
[replay]
mask = "mouth"
retime = "target"
audio = "source"
method = "classic"
colour = "off"
crf = 23
[audio]
capture = "test:440"
[status]
listen = "unix:/run/facebooth/status.sock"
)");
  seed("fuzz_config", "127.0.0.1:8631");

  // Spec bodies (the target puts each scheme in front).
  for (const char* s : {"/dev/video0?width=640&height=480&fps=30&format=mjpeg&buffers=4",
                        "clip.mp4?pace=fast&loop=1&drop=1,2&drop_every=7&stall=3:0.5,9:1&disconnect=20&fps=25",
                        "gpiochip0:17?active_low=1&debounce_ms=30&bias=pull-up",
                        "/dev/video9?offer=yuyv,mjpeg&rates=30,15&unplug=5&drop=1&eagain=2&corrupt=3&open_error=busy",
                        "/run/facebooth/trigger.sock?sigusr1=1", "0.5 press\n1.5 release # comment\n\n2 press\r\n"})
    seed("fuzz_specs", s);

  // MP4: a real (tiny) clip from VideoWriter, and a hand-made box tree with
  // both handler kinds, mdhd v0/v1, stsz/stz2 and elst v0/v1.
  {
    VideoWriterOptions o;
    o.fps = 25;
    VideoWriter w((tmp / "tiny.mp4").string(), 16, 16, o);
    for (int i = 0; i < 3; ++i) w.write(cv::Mat(16, 16, CV_8UC3, cv::Scalar(40 * i, 100, 200)));
    w.finish();
    seed("fuzz_mp4_boxes", slurp(tmp / "tiny.mp4"));
    const std::string moov = box("moov", box("mvhd", std::string(100, '\0')) + trak("vide", 25, 50, 2, false, false) +
                                             trak("soun", 48000, 96000, 94, true, true));
    seed("fuzz_mp4_boxes", box("ftyp", "isom" + be32(0) + "isommp41") + moov + box("mdat", std::string(16, 'x')));
    seed("fuzz_mp4_boxes", box("ftyp", "isom" + be32(0)) + be32(1) + "mdat" + be64(32) + std::string(16, 'x') + moov);
  }

  // TF.js manifest + shard: float32 plain, uint8 and uint16 quantised, float16.
  {
    std::string shard;
    for (int i = 0; i < 6; ++i) {
      const float f = 0.25f * static_cast<float>(i);
      shard.append(reinterpret_cast<const char*>(&f), 4);
    }
    shard += std::string("\x01\x02\x03\x04", 4);
    shard += std::string("\x00\x01\x00\x02", 4);
    shard += std::string("\x00\x3c\x00\xc0", 4);
    const std::string m = R"([{"paths":["w.bin"],"weights":[{"name":"conv/kernel","shape":[1,2,3],"dtype":"float32"},)"
                          R"({"name":"q8","shape":[4],"dtype":"float32","quantization":{"dtype":"uint8","scale":0.5,"min":-1}},)"
                          R"({"name":"q16","shape":[2],"dtype":"float32","quantization":{"dtype":"uint16","scale":0.01,"min":0}},)"
                          R"({"name":"h","shape":[2],"dtype":"float32","quantization":{"dtype":"float16"}}]}])";
    seed("fuzz_tfjs_manifest", part(m) + shard);
  }

  // Job record, as the daemon writes it.
  {
    daemon::Job j;
    j.id = "take-20240101-120000-1";
    j.state = daemon::Job::State::Processing;
    j.take = "/var/lib/facebooth/takes/take-20240101-120000-1.mp4";
    j.track = "/var/lib/facebooth/takes/take-20240101-120000-1.track.json";
    j.target = "/var/lib/facebooth/targets/default";
    j.output = "/var/lib/facebooth/output/take-20240101-120000-1.mp4";
    j.mask = "face";
    j.retime = "source";
    j.audio = "target";
    j.method = "seam";
    j.frames = 90;
    j.quality = {{"frames", 90}, {"flicker", 0.5}};
    daemon::save_job(tmp.string(), j);
    seed("fuzz_job_record", slurp(daemon::job_path(tmp.string(), j.id)));
  }

  // MediaPipe packed assets: loader entry, contours (by reference and inline), the mesh.
  {
    const std::string pb = mesh_pb(470);
    const std::string data = std::string(7, 'z') + pb + "tail";
    const std::string loader = R"(loadPackage({"files":[{"filename":"/face_mesh.binarypb","start":0,"end":7},)"
                               R"({"filename":"/geometry_pipeline_metadata_landmarks.binarypb","start":7,"end":)" +
                               std::to_string(7 + pb.size()) + "}]})";
    const std::string js = R"(var hc=[[61,146],[146,91]];P("FACEMESH_LIPS",hc);P("FACEMESH_LEFT_EYE",[[263,249]]);)"
                           R"(P("FACEMESH_RIGHT_EYE",[[33,7]]);P("FACEMESH_LEFT_EYEBROW",[[276,283]]);)"
                           R"(P("FACEMESH_RIGHT_EYEBROW",[[46,53]]);var ov=[[10,338],[338,297]];P("FACEMESH_FACE_OVAL",ov);)";
    seed("fuzz_mediapipe_mesh", part(loader) + part(js) + data);
  }

  // HTTP requests.
  // (http_response answers as the listener on 127.0.0.1:8631: that Host is served, others are 421.)
  for (const char* r : {"GET /status HTTP/1.0\r\n\r\n", "HEAD / HTTP/1.1\r\nHost: localhost:8631\r\n\r\n",
                        "GET /status.json?x=1 HTTP/1.1\nHost: 127.0.0.1:8631\nUser-Agent: curl\n\n",
                        "POST /status HTTP/1.0\r\n\r\n",
                        "GET /status HTTP/1.1\r\nHost: evil.example\r\n\r\n",
                        "POST /status HTTP/1.1\r\nHost: [::1]:8631\r\nOrigin: http://[::1]:8631\r\nSec-Fetch-Site: same-origin\r\n\r\n"})
    seed("fuzz_http_request", r);

  fs::remove_all(tmp);
  std::printf("%d seeds in %s\n", written, out_root.c_str());
  return 0;
}
