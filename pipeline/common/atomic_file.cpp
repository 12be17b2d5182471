#include "pipeline/common/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "pipeline/common/error.h"

namespace facebooth {

namespace fs = std::filesystem;

namespace {
std::atomic<int> g_counter{0};  // uniqueness within a process; pid across processes

void fsync_path(const std::string& p) {
  const int fd = ::open(p.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}
}  // namespace

AtomicFile::AtomicFile(std::string final_path) : final_(std::move(final_path)) {
  const fs::path p(final_);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error(final_, "output folder " + dir.string() + " does not exist");
  temp_ = (dir / ("." + p.stem().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                  std::to_string(g_counter++) + p.extension().string()))
              .string();
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_, ec);
  }
}

void AtomicFile::commit() {
  std::error_code ec;
  if (!fs::exists(temp_, ec)) throw Error(final_, "nothing was written");
  fsync_path(temp_);
  if (std::rename(temp_.c_str(), final_.c_str()) != 0)
    throw Error(final_, std::string("cannot rename temporary into place: ") + std::strerror(errno));
  const fs::path dir = fs::path(final_).has_parent_path() ? fs::path(final_).parent_path() : fs::path(".");
  fsync_path(dir.string());
  committed_ = true;
}

void write_file_atomically(const std::string& path, const std::string& bytes) {
  AtomicFile f(path);
  {
    std::ofstream out(f.temp_path(), std::ios::binary);
    if (!out) throw Error(path, "cannot open for writing");
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) throw Error(path, "write failed (disk full?)");
  }
  f.commit();
}

}  // namespace facebooth
