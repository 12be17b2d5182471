// faceboothd: the job record of one take — what makes the daemon crash-safe.
//
// Contract: a Job is written (atomically: temp + fsync + rename) to
// <state>/jobs/<id>.json at every state change, BEFORE the work of the next
// state starts, so after SIGKILL or a power cut the record says how far the
// take got:
//   recording  — the camera was running; the take file may be incomplete
//                (a crash here loses the take: the record becomes failed);
//   recorded   — the take (and, unless track is empty, its track) is on disk;
//   processing — replay() was running; its output is written atomically, so
//                a restart simply runs it again;
//   done       — output exists; failed — error says why (the take is kept).
// quality: the take's quality report (to_json(QualityReport), pipeline/quality),
// written after the output, or {"error": why} when it could not be measured;
// null until then and in records from before it existed (they still load).
// unfinished(): jobs in recorded/processing, oldest first — the daemon
// finishes them on start before it listens to the button.
// Ids are "take-YYYYmmdd-HHMMSS-N" (local time, N from 1 so that two takes in
// one second differ; new_job_id checks existing records and outputs).
// A record's id names its files, so load_job refuses one that is not a safe
// name (names.h: no '/', "..", NUL; ≤ 128 bytes) or not the record's file name.
// take/track/output "" in a done or failed record: that file was deleted
// (retention.h; `deleted` says when): a record never points at a file the
// retention deleted. (A failed job's output names the result it never wrote.)
// Errors: Error("<record path>: <problem>") for an unreadable record.
#pragma once

#include "pipeline/common/timestamp.h"

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace facebooth::daemon {

struct Job {
  enum class State { Recording, Recorded, Processing, Done, Failed };
  std::string id;
  State state = State::Recording;
  std::string take;    // raw take (video, with captured audio if any)
  std::string track;   // its on-the-fly track (empty: track it from the file)
  std::string target;  // prepared target folder
  std::string output;  // result video
  // Replay options as config strings (parse_* in replay.h).
  std::string mask, retime, audio, method, colour = "auto", membrane = "ratio", parse = "on";
  int crf = 18;
  int core_rings = 1;
  int64_t frames = 0;          // recorded
  int64_t filled_frames = 0;   // camera drops filled by repeating the last frame
  int64_t tracked_live = 0;    // frames tracked during the take (the rest from the file)
  std::string error;           // failed: why
  std::string created, finished;  // ISO 8601 local time
  double processing_s = 0;     // end of take -> output on disk
  bool streamed = false;       // composited while the take recorded (replay.stream), not after it
  nlohmann::json quality;      // per-take quality report (null: none yet)
  // The visitor's files deleted (retention.h): take, track and output are
  // then "", and these say when and why ("" while the files are kept).
  std::string deleted;         // ISO 8601 local time of the last deletion
  std::string deleted_why;     // "visitor" (their "delete my video") or "retention"
};

const char* to_string(Job::State s);
Job::State parse_job_state(const std::string& s, const std::string& subject);

std::string job_path(const std::string& state_dir, const std::string& id);
void save_job(const std::string& state_dir, const Job& job);
Job load_job(const std::string& path);
std::vector<Job> load_jobs(const std::string& state_dir);   // every record, by id
std::vector<Job> unfinished(const std::string& state_dir);  // recorded/processing/recording

std::string new_job_id(const std::string& state_dir, const std::string& output_dir);
// Before replay: the job's output is none of its inputs (the take, its track,
// the target folder, its target.json and clip), nor is the take or its track
// one of the target's files — a hand-edited or stale record cannot make the
// booth overwrite a target clip. Throws Error naming both paths (same_file.h).
void check_job_paths(const Job& job);
using facebooth::now_iso8601;  // pipeline/common/timestamp.h

}  // namespace facebooth::daemon
