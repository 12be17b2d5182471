// systemd/faceboothd.service passes `systemd-analyze verify` (with ExecStart
// pointing at this build's faceboothd, since verify checks the binary exists).
#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <regex>

#include "tests/daemon/daemon_test_util.h"

using namespace facebooth::test;
namespace fs = std::filesystem;

namespace {
std::string find_program(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::string p = path ? path : "/usr/bin:/bin";
  size_t from = 0;
  while (from <= p.size()) {
    const size_t to = p.find(':', from);
    const fs::path cand = fs::path(p.substr(from, to == std::string::npos ? std::string::npos : to - from)) / name;
    if (fs::exists(cand)) return cand.string();
    if (to == std::string::npos) break;
    from = to + 1;
  }
  return "";
}
}  // namespace

TEST_CASE("systemd: faceboothd.service passes systemd-analyze verify", "[daemon][systemd]") {
  const std::string analyze = find_program("systemd-analyze");
  if (analyze.empty()) {
    WARN("systemd-analyze is not installed: the unit is not verified (install package systemd)");
    return;
  }
  const std::string unit_text = read_text(std::string(FACEBOOTH_SOURCE_DIR) + "/systemd/faceboothd.service");
  // What the issue asks of the unit.
  for (const char* key : {"Type=notify", "WatchdogSec=", "Restart=on-failure", "User=facebooth",
                          "SupplementaryGroups=video gpio", "ProtectSystem=strict", "StateDirectory=facebooth",
                          "DeviceAllow=char-video4linux", "DeviceAllow=char-gpiochip"}) {
    INFO(key);
    CHECK(unit_text.find(key) != std::string::npos);
  }
  const std::string bin = std::string(FACEBOOTH_BIN_DIR) + "/faceboothd";
  REQUIRE(fs::exists(bin));
  const std::string dir = fresh_dir("unit");
  const std::string unit = dir + "/faceboothd.service";
  write_text(unit, std::regex_replace(unit_text, std::regex("/usr/bin/faceboothd"), bin));
  const std::string cmd = analyze + " verify --man=no " + unit + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  REQUIRE(p);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int st = ::pclose(p);
  INFO(out);
  CHECK(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 0);
  // Warnings about other units on this machine are not ours; none may name ours.
  CHECK(out.find("faceboothd.service") == std::string::npos);
}
