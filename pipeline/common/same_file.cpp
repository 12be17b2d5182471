// same_file() and refuse_overwrite() (same_file.h).
#include "pipeline/common/same_file.h"

#include <filesystem>
#include <system_error>

#include "pipeline/common/error.h"

namespace facebooth {

namespace fs = std::filesystem;

namespace {

// Absolute, normalised, every existing symlink on the way resolved.
fs::path resolved(const std::string& p) {
  std::error_code ec;
  fs::path r = fs::weakly_canonical(fs::absolute(p, ec), ec);
  if (ec) r = fs::absolute(p, ec).lexically_normal();
  return r;
}

}  // namespace

bool same_file(const std::string& a, const std::string& b) {
  if (a.empty() || b.empty()) return false;
  std::error_code ec;
  // Device and inode: hard links, symlinks, bind mounts.
  if (fs::exists(a, ec) && fs::exists(b, ec)) {
    const bool eq = fs::equivalent(a, b, ec);
    if (!ec) return eq;
  }
  return resolved(a) == resolved(b);
}

void refuse_overwrite(const std::string& output, const std::vector<std::string>& inputs) {
  for (const std::string& in : inputs)
    if (same_file(output, in))
      throw Error(output, "is the same file as the input " + in + "; refusing to overwrite it (choose another output)");
}

}  // namespace facebooth
