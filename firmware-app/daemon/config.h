// faceboothd: the daemon's configuration (a TOML file, docs/daemon.md).
//
// Contract: load_config(path) reads and checks the whole file before the
// daemon touches any device: every key has a default (docs/daemon.md lists
// them), unknown tables or keys and bad values throw facebooth::Error with one
// line "<file>:<line>: <key>: <problem>" (line 0 when the key is missing).
// Checks are on the values only (a target folder is checked when the daemon
// loads it; camera and trigger specs when they are built, and by
// `faceboothd --check`, which parses them opening no device), so a config can be
// validated on a machine without the booth's hardware.
// Plain value type; no I/O besides reading the file.
// check_output_dir(config): the one check that needs the file system — the
// daemon runs it before it loads anything, and `--check` too. paths.output
// must be neither one of targets.folders nor inside one, nor the folder (or
// inside the folder) of the active target's original clip (its target.json
// names it), nor the takes folder (<paths.state>/takes: a result
// <id>.mp4 would replace the take <id>.mp4): no result may replace an
// input. Paths are compared resolved (symlinks, "..", hard-linked or
// bind-mounted folders: same_file.h), so a folder that does not exist yet is
// compared by name. Throws Error "<file>:<line>: paths.output: '<dir>' is …"
// (one line). Cost: a few stat(2) a folder level; reads the active target's
// target.json (an unreadable one is left to load_target to report).
#pragma once

#include <string>
#include <vector>

#include "pipeline/replay/replay.h"

namespace facebooth::daemon {

struct StatusEndpoint {
  enum class Kind { None, Tcp, Unix };
  Kind kind = Kind::None;
  std::string host = "127.0.0.1";  // Tcp: loopback only
  int port = 0;                    // Tcp
  std::string path;                // Unix
};

// [privacy]: how long the booth keeps what it records of its visitors
// (retention.h). Hours; inf (TOML `inf`) keeps for ever.
struct Privacy {
  double keep_takes_h = 0;     // raw take + its track; 0: deleted as soon as its job ends
  double keep_results_h = 24;  // result video (and then its job record)
  double purge_every_min = 5;  // the purge runs at start and this often while idle
};

// [share]: the optional LAN listener serving results behind expiring links (share.h).
struct ShareConfig {
  bool enabled = false;       // listen set
  std::string host;           // IPv4 address to bind ("0.0.0.0": every interface)
  int port = 0;
  std::string url;            // base of the links ("http://host:port"); "": made from the booth's address
  double expires_min = 30;    // a link's life
  int max_downloads = 5;      // downloads a link allows (a request from the file's first byte is one)
};

struct Config {
  std::string file;  // where it was read from (subject of errors)

  std::string camera;   // camera spec (capture/camera.h make_camera)
  std::string trigger;  // trigger spec (capture/trigger.h make_trigger)
  std::string led;      // status LED spec (capture/status_led.h), empty: none

  std::vector<std::string> targets;  // prepared target folders (prepare_target)
  std::string active_target;         // one of `targets`

  double take_length_s = 0;     // 0: the active target's duration
  int track_queue_frames = 90;  // frames waiting for the tracker before it falls back to the file
  double camera_timeout_s = 2;  // no frame for this long mid-take: the camera failed

  std::string output_dir = "/var/lib/facebooth/output";
  int output_dir_line = 0;  // where paths.output is in the file (0: the default)
  std::string state_dir = "/var/lib/facebooth";
  std::string model;      // empty: the installed default model
  std::string predictor;  // empty: dlib's default 68-point predictor

  // Replay (same meaning as `facebooth replay`'s options).
  std::string mask = "face";
  RetimeDirection retime = RetimeDirection::SourceToTarget;
  AudioChoice audio = AudioChoice::Target;
  BlendMethod method = BlendMethod::Seam;
  ColourMode colour = ColourMode::Auto;
  MembraneKind membrane = MembraneKind::Ratio;
  bool parse = true;  // the face parse, in the result and the live composite preview
  // Composite while the take records (StreamingReplay, replay.h) where the
  // replay options allow it (stream_unsupported()); off (the default: on a
  // 2-core booth the streaming worker does not yet keep up beside the
  // tracker, and ends later than the whole clip): replay() on the finished
  // take, the whole clip at once.
  bool stream = false;
  int core_rings = 1;  // mask face: the source keeps everything this many rings inside the outline
  int crf = 18;

  // Audio recorded with the take: "" none, "alsa:<device>" (GStreamer's
  // alsasrc), "test:<hz>" (a live audiotestsrc tone, for tests and demos).
  std::string audio_capture;

  StatusEndpoint status;  // GET /status server; None: only the status file

  Privacy privacy;
  ShareConfig share;
};

Config load_config(const std::string& path);
// The same from text (tests); `name` is the file name used in errors.
Config parse_config(const std::string& text, const std::string& name);

void check_output_dir(const Config& config);

StatusEndpoint parse_status_endpoint(const std::string& text, const std::string& where);

}  // namespace facebooth::daemon
