// facebooth batch: the results file and what makes a shot current.
//
// Contract:
// - <work>/results.json is ONE JSON object {"version": 1, "manifest": path,
//   "shots": {id: record}, "slurm": {...} (after --submit)}; a record is
//   {"id", "index", "status": "running" | "done" | "failed", "source",
//   "target", "prepared", "output", "options", "inputs": {"source", "target",
//   "mask", "model", "options": XXH3-64 hex}, "output_hash", "frames",
//   "seconds": {"total", "track", <replay stages>, "quality"}, "quality":
//   to_json(QualityReport) | {"error"}, "error", "host", "pid", "slurm":
//   {"job", "task"}, "started", "finished"}.
// - update_record()/update_results() are read-modify-write under flock(2) on
//   <work>/results.json.lock, the file itself replaced atomically (temp +
//   fsync + rename): local workers and Slurm tasks on other nodes (a shared
//   file system with working locks) may finish at once and none is lost;
//   readers (read_results) never see half a file and need no lock.
// - shot_inputs(): the XXH3-64 of every input's bytes — the source, the target
//   clip (a prepared folder: its target.json and its clip), a painted mask,
//   the model file — and of ShotOptions::canonical(). Hashes are memoised per
//   (path, size, mtime) within the process, so a rerun hashes each file once.
// - current(): the record is done, its output exists and still has its
//   recorded hash, and its inputs are shot_inputs() now: a rerun skips it.
//   why_not_current() says which of these failed ("never run", "source
//   changed", "output missing", ...).
// - prepared_dir(): <work>/prepared/<clip stem>-<16 hex> for a shot whose
//   target is a video (the hex: XXH3-64 over the clip's and the model file's
//   hashes); the target itself for a prepared folder. is_prepared(): that
//   folder has its target.json.
// Errors: Error("<path>: <problem>") for an unreadable file or a corrupt
//   results file (never silently reset: it would rerun a whole production).
#pragma once

#include "pipeline/common/timestamp.h"

#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "firmware-app/batch/manifest.h"

namespace facebooth::batch {

std::string file_hash(const std::string& path);  // XXH3-64, 16 hex digits
std::string text_hash(const std::string& text);

nlohmann::json shot_inputs(const Shot& shot);
std::string prepared_dir(const Manifest& m, const Shot& shot);
bool is_prepared(const std::string& dir);

nlohmann::json read_results(const Manifest& m);  // {} shape with empty "shots" when there is no file yet
nlohmann::json record_of(const nlohmann::json& results, const std::string& id);  // null when none
std::string why_not_current(const nlohmann::json& record, const Shot& shot);      // "" = current
inline bool current(const nlohmann::json& record, const Shot& shot) { return why_not_current(record, shot).empty(); }

void update_results(const Manifest& m, const std::function<void(nlohmann::json& results)>& change);
void update_record(const Manifest& m, const nlohmann::json& record);  // shots[record.id] = record

using facebooth::now_iso8601;  // pipeline/common/timestamp.h
std::string host_name();

}  // namespace facebooth::batch
