#pragma once
// Helpers for the bad-input suite: run a real binary with a timeout, list a
// folder, write files. Nothing here uses Catch (the runner calls it from
// worker threads; assertions happen on the main thread).
#include <map>
#include <string>
#include <vector>

namespace facebooth::test {

struct ToolRun {
  bool timed_out = false;
  bool signalled = false;
  int signal = 0;
  int exit_code = -1;
  double seconds = 0;
  std::string out, err;
};

// Runs argv[0] (an absolute path) with argv, environment `env` added to ours,
// stdout and stderr captured; kills it (SIGKILL, the whole process group)
// after timeout_s.
ToolRun run_tool(const std::vector<std::string>& argv, double timeout_s,
                 const std::map<std::string, std::string>& env = {});

// Every entry below `dir` (files and folders, hidden ones included), as paths
// relative to it, sorted.
std::vector<std::string> list_tree(const std::string& dir);

std::string read_bytes(const std::string& path);
void write_bytes(const std::string& path, const std::string& bytes);

// Lines of `text` (no trailing empty line).
std::vector<std::string> lines_of(const std::string& text);

}  // namespace facebooth::test
