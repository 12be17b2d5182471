// faceboothd job records: JSON files in <state>/jobs, written atomically (job.h).
#include "firmware-app/daemon/job.h"

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "firmware-app/daemon/names.h"
#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/common/same_file.h"
#include "pipeline/common/timestamp.h"
#include "pipeline/replay/replay.h"

namespace facebooth::daemon {

namespace fs = std::filesystem;
using nlohmann::json;

const char* to_string(Job::State s) {
  switch (s) {
    case Job::State::Recording: return "recording";
    case Job::State::Recorded: return "recorded";
    case Job::State::Processing: return "processing";
    case Job::State::Done: return "done";
    case Job::State::Failed: return "failed";
  }
  return "?";
}

Job::State parse_job_state(const std::string& s, const std::string& subject) {
  for (const auto st : {Job::State::Recording, Job::State::Recorded, Job::State::Processing, Job::State::Done,
                        Job::State::Failed}) {
    if (s == to_string(st)) return st;
  }
  throw Error(subject, "unknown job state '" + s + "'");
}

std::string job_path(const std::string& state_dir, const std::string& id) {
  check_safe_name(id, "job id", (fs::path(state_dir) / "jobs").string());
  return (fs::path(state_dir) / "jobs" / (id + ".json")).string();
}

void save_job(const std::string& state_dir, const Job& j) {
  json o = {{"version", 1},          {"id", j.id},
                  {"state", to_string(j.state)},
                  {"take", j.take},        {"track", j.track},
                  {"target", j.target},    {"output", j.output},
                  {"options", {{"mask", j.mask}, {"retime", j.retime}, {"audio", j.audio}, {"method", j.method},
                               {"colour", j.colour}, {"membrane", j.membrane}, {"parse", j.parse}, {"core_rings", j.core_rings}, {"crf", j.crf}}},
                  {"frames", j.frames},    {"filled_frames", j.filled_frames},
                  {"tracked_live", j.tracked_live},
                  {"error", j.error},      {"created", j.created},
                  {"finished", j.finished}, {"processing_s", j.processing_s}, {"streamed", j.streamed}};
  if (!j.quality.is_null()) o["quality"] = j.quality;
  if (!j.deleted.empty()) o["deleted"] = {{"time", j.deleted}, {"why", j.deleted_why}};
  fs::create_directories(fs::path(state_dir) / "jobs");
  write_file_atomically(job_path(state_dir, j.id), o.dump(2) + "\n");
}

namespace {

// An integer field of a record, within [lo, hi]: a float, a string or a huge
// number is a bad record, not an undefined conversion.
int64_t bounded_integer(const json& o, const char* key, int64_t fallback, int64_t lo, int64_t hi,
                        const std::string& path) {
  if (!o.contains(key)) return fallback;
  const json& v = o.at(key);
  if (!v.is_number_integer()) throw Error(path, std::string("bad job record (") + key + " is not an integer)");
  if (v.is_number_unsigned() ? v.get<uint64_t>() > static_cast<uint64_t>(hi) : (v.get<int64_t>() < lo || v.get<int64_t>() > hi))
    throw Error(path, std::string("bad job record (") + key + " is out of range [" + std::to_string(lo) + ", " +
                          std::to_string(hi) + "])");
  return v.is_number_unsigned() ? static_cast<int64_t>(v.get<uint64_t>()) : v.get<int64_t>();
}

}  // namespace

Job load_job(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(path, "cannot read job record");
  try {
    const json o = json::parse(in);
    Job j;
    j.id = o.at("id").get<std::string>();
    j.state = parse_job_state(o.at("state").get<std::string>(), path);
    j.take = o.at("take").get<std::string>();
    j.track = o.value("track", "");
    j.target = o.at("target").get<std::string>();
    j.output = o.at("output").get<std::string>();
    const json& op = o.at("options");
    j.mask = op.at("mask").get<std::string>();
    j.retime = op.at("retime").get<std::string>();
    j.audio = op.at("audio").get<std::string>();
    j.method = op.at("method").get<std::string>();
    j.colour = op.value("colour", "auto");
    j.membrane = op.value("membrane", "ratio");
    j.parse = op.value("parse", "on");
    constexpr int64_t kMaxFrames = int64_t{1} << 40;
    j.crf = static_cast<int>(bounded_integer(op, "crf", 18, 0, 50, path));
    j.core_rings = static_cast<int>(bounded_integer(op, "core_rings", 1, 0, 20, path));
    j.frames = bounded_integer(o, "frames", 0, 0, kMaxFrames, path);
    j.filled_frames = bounded_integer(o, "filled_frames", 0, 0, kMaxFrames, path);
    j.tracked_live = bounded_integer(o, "tracked_live", 0, 0, kMaxFrames, path);
    j.error = o.value("error", "");
    j.created = o.value("created", "");
    j.finished = o.value("finished", "");
    j.processing_s = o.value("processing_s", 0.0);
    j.streamed = o.value("streamed", false);
    if (o.contains("quality")) j.quality = o.at("quality");
    if (o.contains("deleted")) {
      j.deleted = o.at("deleted").value("time", "");
      j.deleted_why = o.at("deleted").value("why", "");
    }
    // The id names the record's files (job_path, the daemon's take and
    // output paths): a safe name, and this record's own.
    check_safe_name(j.id, "job id", path);
    if (fs::path(path).stem().string() != j.id) throw Error(path, "the record's id '" + j.id + "' is not its file name");
    return j;
  } catch (const json::exception& e) {
    throw Error(path, std::string("bad job record (") + e.what() + ")");
  }
}

std::vector<Job> load_jobs(const std::string& state_dir) {
  std::vector<Job> out;
  const fs::path dir = fs::path(state_dir) / "jobs";
  if (!fs::is_directory(dir)) return out;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && e.path().extension() == ".json" && name[0] != '.') files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) out.push_back(load_job(f.string()));
  return out;
}

std::vector<Job> unfinished(const std::string& state_dir) {
  std::vector<Job> out;
  for (auto& j : load_jobs(state_dir)) {
    if (j.state != Job::State::Done && j.state != Job::State::Failed) out.push_back(std::move(j));
  }
  return out;
}

std::string new_job_id(const std::string& state_dir, const std::string& output_dir) {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  localtime_r(&t, &tm);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "take-%Y%m%d-%H%M%S", &tm);
  for (int n = 1;; ++n) {
    const std::string id = std::string(stamp) + "-" + std::to_string(n);
    if (!fs::exists(job_path(state_dir, id)) && !fs::exists(fs::path(output_dir) / (id + ".mp4"))) return id;
  }
}

void check_job_paths(const Job& j) {
  std::vector<std::string> target = target_inputs(j.target);
  refuse_overwrite(j.take, target);
  refuse_overwrite(j.track, target);
  target.push_back(j.take);
  target.push_back(j.track);
  refuse_overwrite(j.output, target);
}

}  // namespace facebooth::daemon
