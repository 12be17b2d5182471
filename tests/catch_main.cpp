// The one Catch2 main, compiled once for every test executable. After a run
// that passed it removes the run's scratch folders: the tests name them after
// their process (facebooth-…-<pid>, fb_…_<pid> under the temporary
// directory). A failed run keeps them, to be looked at.
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include <unistd.h>

#if defined(__SANITIZE_ADDRESS__)
// LeakSanitizer suppressions for the ASan build (FACEBOOTH_SANITIZE=ON): GLib
// allocates a 16 KiB buffer once per process when GStreamer initialises and
// never frees it by design; it is not a leak of ours. LSan calls this hook.
extern "C" const char* __lsan_default_suppressions() { return "leak:libglib-2.0.so\n"; }
#endif

namespace {

bool is_scratch_of(const std::string& name, const std::string& pid) {
  const bool prefix = name.rfind("facebooth-", 0) == 0 || name.rfind("fb_", 0) == 0;
  if (!prefix || name.size() <= pid.size() + 1) return false;
  const size_t at = name.size() - pid.size();
  return name.compare(at, pid.size(), pid) == 0 && (name[at - 1] == '-' || name[at - 1] == '_');
}

void remove_scratch() {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path tmp = fs::temp_directory_path(ec);
  if (ec) return;
  const std::string pid = std::to_string(::getpid());
  std::vector<fs::path> ours;
  for (fs::directory_iterator it(tmp, ec), end; !ec && it != end; it.increment(ec))
    if (is_scratch_of(it->path().filename().string(), pid)) ours.push_back(it->path());
  for (const fs::path& p : ours) fs::remove_all(p, ec);
}

}  // namespace

int main(int argc, char** argv) {
  const int result = Catch::Session().run(argc, argv);
  if (result == 0) remove_scratch();
  return result;
}
