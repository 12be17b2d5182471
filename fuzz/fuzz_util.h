// facebooth fuzzing: what every libFuzzer target shares.
//
// Contract of a target: the parser under test is fed the fuzzer's bytes the
// way the program feeds it a file (parsers that read a path get a scratch
// file, rewritten for every input). The parser may accept the input or throw
// facebooth::Error; anything else is a finding and aborts the run, so that
// libFuzzer saves the input:
//   - a crash, a sanitizer report (ASan, UBSan) or a hang (libFuzzer's -timeout);
//   - an exception other than facebooth::Error (std::bad_alloc, a json or
//     std::out_of_range escaping: the user would see "internal error");
//   - an Error whose one line does not name the input (`expect_names`);
//   - an accepted value that breaks the parser's own contract (`require`),
//     e.g. an index past the mesh, a non-finite size.
// Huge allocations are findings too: the scripts run targets with
// -malloc_limit_mb, so "absurd sizes" must be refused before allocating.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "pipeline/common/error.h"

namespace facebooth::fuzz {

[[noreturn]] inline void finding(const std::string& what) {
  std::fprintf(stderr, "FINDING: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

inline void require(bool ok, const char* what) {
  if (!ok) finding(std::string("accepted input breaks the contract: ") + what);
}

// A per-process scratch folder under $TMPDIR (or /tmp), removed at exit (the
// name is never freed, so the exit handler can still read it).
inline const std::string& scratch_dir() {
  static const std::string* dir = [] {
    const char* t = std::getenv("TMPDIR");
    const std::filesystem::path d =
        std::filesystem::path(t && *t ? t : "/tmp") / ("facebooth-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    auto* name = new std::string(d.string());
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(scratch_dir(), ec);
    });
    return name;
  }();
  return *dir;
}

inline std::string write_scratch(const std::string& name, std::string_view bytes) {
  const std::string path = scratch_dir() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) finding("cannot write the scratch file " + path);
  return path;
}

// Splits "<u16 little-endian length><part><rest>" (the multi-file targets'
// input format; fuzz/make_seeds writes seeds in it). A short input gives an
// empty first part.
inline std::string_view take_part(std::string_view& in) {
  if (in.size() < 2) {
    in = {};
    return {};
  }
  size_t n = static_cast<unsigned char>(in[0]) | (static_cast<size_t>(static_cast<unsigned char>(in[1])) << 8);
  in.remove_prefix(2);
  if (n > in.size()) n = in.size();
  const std::string_view part = in.substr(0, n);
  in.remove_prefix(n);
  return part;
}

// Runs f(); facebooth::Error must name `subject`, any other exception is a finding.
template <typename F>
void expect_names(const std::string& subject, F&& f) {
  try {
    f();
  } catch (const facebooth::Error& e) {
    const std::string m = e.what();
    if (m.find(subject) == std::string::npos) finding("error does not name " + subject + ": " + m);
    if (m.find('\n') != std::string::npos) finding("error is not one line: " + m);
  } catch (const std::exception& e) {
    finding(std::string("exception other than facebooth::Error (an \"internal error\" to the user): ") + e.what());
  }
}

}  // namespace facebooth::fuzz
