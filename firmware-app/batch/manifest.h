// facebooth batch: the shot manifest — many `facebooth replay`s in one file.
//
// Takes: a TOML file (".toml") or a JSON file (".json", the same keys):
//     work = "shots.batch"          # optional; default "<manifest stem>.batch" beside it
//     [defaults]                    # optional; every key also a shot override
//     mask = "face"                 # face | eyes | eyes-nose | mouth | a painted PNG
//     retime = "source"             # source | target | off
//     audio = "target"              # target | source | none
//     method = "seam"               # seam | mask | frame | classic
//     colour = "auto"               # auto | off
//     membrane = "ratio"            # ratio | additive
//     core_rings = 1                # 0..20
//     crf = 18                      # 0..51
//     model = ""                    # face model file; empty: the installed default
//     quality_stride = 10           # identity descriptor every Nth frame; 0: no identity figures
//     quality = true                # false: no quality report (saves ~40 ms a frame)
//     [[shot]]                      # one or more
//     id = "sc01-t03"               # [A-Za-z0-9._-], ≤ 128 bytes, unique
//     source = "takes/sc01.mp4"     # the face to put in (a video)
//     target = "plates/sc01.mp4"    # a video, or a folder from `facebooth prepare`
//     output = "out/sc01-t03.mp4"   # the result (MP4)
//     mask = "mouth"                # any default overridden for this shot
//   Relative paths are relative to the manifest's folder; all paths are kept
//   absolute and normalised.
// Guarantees: load_manifest() checks the WHOLE manifest before anything runs
//   and throws one ManifestError whose problems() are one line a problem, each naming
//   the manifest and the shot ("shots.toml: shot 'sc01': source x.mp4 does not
//   exist"): a parse error (with its line), an unknown key (a typo is not
//   silently a default), a missing or duplicate id, a missing source, target,
//   painted mask or model, a target folder without target.json, a bad option
//   value, and outputs that are not distinct (same_file.h: hard links and
//   symlinks too) or that name an input of any shot, the manifest or the
//   batch's work folder. Output folders need not exist (the worker makes them).
//   Decodes nothing: a clip that exists but is not a video fails its shot.
// Prepared targets: a shot whose target is a video replays into
//   <work>/prepared/<stem>-<key>/, where key = XXH3-64 of the clip's content
//   hash and the model file's: each distinct (clip, model) is tracked once,
//   and a changed clip or model is a new folder (a stale one is never used).
// Errors: Error as above; Error("<manifest>: ...") for an unreadable file.
// Cost: a stat per path, plus reading the target.json of prepared folders.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/common/error.h"

namespace facebooth::batch {

// Every problem of a manifest; what() is one line holding them all ("; "-separated).
class ManifestError : public Error {
 public:
  ManifestError(const std::string& manifest, std::vector<std::string> problems);
  const std::vector<std::string>& problems() const { return problems_; }

 private:
  std::vector<std::string> problems_;
};

// The replay options of a shot: config strings (parse_* in replay.h).
struct ShotOptions {
  std::string mask = "face", retime = "source", audio = "target", method = "seam", colour = "auto",
              membrane = "ratio";
  int core_rings = 1;
  int crf = 18;
  std::string model;  // absolute path; empty: the installed default
  int quality_stride = 10;
  bool quality = true;  // measure the result (pipeline/quality) into its record
  bool painted_mask() const;  // mask is a PNG file (absolute path)
  std::string canonical() const;  // every option, one fixed order: hashed into the shot's inputs
};

struct Shot {
  size_t index = 0;         // position in the manifest (the Slurm array task)
  std::string id;
  std::string source;       // absolute
  std::string target;       // absolute: a video or a prepared folder, as written
  bool target_is_video = false;
  std::string output;       // absolute
  ShotOptions options;
};

struct Manifest {
  std::string path;         // absolute
  std::string work_dir;     // absolute: results.json, prepared/, logs/, slurm/
  std::vector<Shot> shots;
  std::string results_path() const;  // <work>/results.json
  std::string logs_dir() const;      // <work>/logs
  const Shot& shot(const std::string& id) const;  // Error if none
};

Manifest load_manifest(const std::string& path);

// The model file a shot uses (its option, else the installed default).
std::string model_path(const ShotOptions& o);

}  // namespace facebooth::batch
