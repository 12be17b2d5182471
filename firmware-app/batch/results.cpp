// The batch's results file and input hashes (results.h).
#include "firmware-app/batch/results.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <tuple>
#include <vector>

#include <xxhash.h>

#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/common/timestamp.h"
#include "pipeline/replay/replay.h"

namespace facebooth::batch {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string hex64(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

}  // namespace

std::string text_hash(const std::string& text) { return hex64(XXH3_64bits(text.data(), text.size())); }

std::string file_hash(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw Error(path, std::string("cannot read (") + std::strerror(errno) + ")");
  using Key = std::tuple<std::string, int64_t, int64_t, int64_t>;
  static std::mutex mu;
  static std::map<Key, std::string> memo;
  const Key key{path, static_cast<int64_t>(st.st_size), static_cast<int64_t>(st.st_mtim.tv_sec),
                static_cast<int64_t>(st.st_mtim.tv_nsec)};
  {
    const std::lock_guard<std::mutex> lock(mu);
    const auto it = memo.find(key);
    if (it != memo.end()) return it->second;
  }
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(path, std::string("cannot read (") + std::strerror(errno) + ")");
  XXH3_state_t* state = XXH3_createState();
  XXH3_64bits_reset(state);
  std::vector<char> buf(1 << 20);
  for (;;) {
    const ssize_t n = ::read(fd, buf.data(), buf.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int e = errno;
      ::close(fd);
      XXH3_freeState(state);
      throw Error(path, std::string("cannot read (") + std::strerror(e) + ")");
    }
    if (n == 0) break;
    XXH3_64bits_update(state, buf.data(), static_cast<size_t>(n));
  }
  ::close(fd);
  const std::string h = hex64(XXH3_64bits_digest(state));
  XXH3_freeState(state);
  const std::lock_guard<std::mutex> lock(mu);
  memo[key] = h;
  return h;
}

namespace {

// A prepared folder's bytes: its track and the clip it replays into.
std::string folder_hash(const std::string& dir) {
  const std::vector<std::string> files = target_inputs(dir);  // dir, target.json, its clip copy, the original
  std::string all = file_hash(files.at(1));
  const std::string clip = fs::exists(files.at(2)) ? files.at(2) : files.at(3);
  all += file_hash(clip);
  return text_hash(all);
}

}  // namespace

json shot_inputs(const Shot& s) {
  json in;
  in["source"] = file_hash(s.source);
  in["target"] = s.target_is_video ? file_hash(s.target) : folder_hash(s.target);
  in["mask"] = s.options.painted_mask() ? json(file_hash(s.options.mask)) : json(nullptr);
  in["model"] = file_hash(model_path(s.options));
  in["options"] = text_hash(s.options.canonical());
  return in;
}

std::string prepared_dir(const Manifest& m, const Shot& s) {
  if (!s.target_is_video) return s.target;
  const std::string key = text_hash(file_hash(s.target) + file_hash(model_path(s.options)));
  return (fs::path(m.work_dir) / "prepared" / (fs::path(s.target).stem().string() + "-" + key)).string();
}

bool is_prepared(const std::string& dir) { return fs::is_regular_file(fs::path(dir) / "target.json"); }

json read_results(const Manifest& m) {
  const std::string p = m.results_path();
  if (!fs::exists(p)) return {{"version", 1}, {"manifest", m.path}, {"shots", json::object()}};
  std::ifstream in(p);
  if (!in) throw Error(p, "cannot read the results file");
  try {
    json r = json::parse(in);
    if (!r.is_object() || !r.contains("shots") || !r.at("shots").is_object())
      throw Error(p, "not a facebooth batch results file (no \"shots\" object)");
    return r;
  } catch (const json::exception& e) {
    throw Error(p, std::string("corrupt results file (") + e.what() + "); move it away to start the batch afresh");
  }
}

json record_of(const json& results, const std::string& id) {
  const json& shots = results.at("shots");
  return shots.contains(id) ? shots.at(id) : json();
}

std::string why_not_current(const json& r, const Shot& s) {
  if (r.is_null()) return "never run";
  const std::string status = r.value("status", "");
  if (status != "done") return status.empty() ? "no status" : status;
  if (!fs::exists(s.output)) return "output missing";
  if (r.value("output", "") != s.output) return "output path changed";
  if (r.value("output_hash", "") != file_hash(s.output)) return "output changed since";
  const json now = shot_inputs(s);
  const json& was = r.contains("inputs") ? r.at("inputs") : json::object();
  for (auto it = now.begin(); it != now.end(); ++it)
    if (!was.contains(it.key()) || was.at(it.key()) != it.value()) return it.key() + " changed";
  return "";
}

namespace {

// flock(2) on <work>/results.json.lock for the life of the object.
class ResultsLock {
 public:
  explicit ResultsLock(const std::string& results) : path_(results + ".lock") {
    fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) throw Error(path_, std::string("cannot open the lock file (") + std::strerror(errno) + ")");
    while (::flock(fd_, LOCK_EX) != 0) {
      if (errno == EINTR) continue;
      const int e = errno;
      ::close(fd_);
      throw Error(path_, std::string("cannot lock (") + std::strerror(e) + ")");
    }
  }
  ~ResultsLock() { ::close(fd_); }  // closing releases the lock
  ResultsLock(const ResultsLock&) = delete;
  ResultsLock& operator=(const ResultsLock&) = delete;

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace

void update_results(const Manifest& m, const std::function<void(json& results)>& change) {
  std::error_code ec;
  fs::create_directories(m.work_dir, ec);
  if (ec) throw Error(m.work_dir, "cannot create the batch's work folder (" + ec.message() + ")");
  const ResultsLock lock(m.results_path());
  json r = read_results(m);
  r["version"] = 1;
  r["manifest"] = m.path;
  change(r);
  r["updated"] = now_iso8601();
  // A path or message with bytes that are not UTF-8 is written with U+FFFD, not an exception.
  write_file_atomically(m.results_path(), r.dump(1, ' ', false, json::error_handler_t::replace) + "\n");
}

void update_record(const Manifest& m, const json& record) {
  update_results(m, [&](json& r) { r["shots"][record.at("id").get<std::string>()] = record; });
}

std::string host_name() {
  char buf[256] = {};
  if (::gethostname(buf, sizeof buf - 1) != 0) return "?";
  return buf;
}

}  // namespace facebooth::batch
