#include "pipeline/common/paths.h"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>

#include "pipeline/common/error.h"

namespace facebooth {

namespace fs = std::filesystem;

std::string executable_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return ".";
  return exe.parent_path().string();
}

std::vector<std::string> data_dirs() {
  std::vector<std::string> dirs;
  if (const char* env = std::getenv("FACEBOOTH_DATA_DIR"); env && *env) dirs.emplace_back(env);
  dirs.push_back((fs::path(executable_dir()) / ".." / "share" / "facebooth").lexically_normal().string());
  dirs.push_back((fs::path(FACEBOOTH_INSTALL_PREFIX) / "share" / "facebooth").string());
  return dirs;
}

std::string find_data_file(const std::string& name) {
  std::string looked;
  for (const auto& d : data_dirs()) {
    const fs::path p = fs::path(d) / name;
    std::error_code ec;
    if (fs::exists(p, ec)) return p.string();
    looked += (looked.empty() ? "" : ", ") + d;
  }
  throw Error(name, "not found in " + looked + " (run scripts/setup, or set FACEBOOTH_DATA_DIR)");
}

std::string cache_dir() {
  if (const char* env = std::getenv("FACEBOOTH_CACHE_DIR"); env && *env) return env;
  return FACEBOOTH_SOURCE_CACHE_DIR;
}

}  // namespace facebooth
