// systemd/faceboothd.service passes `systemd-analyze verify` (with ExecStart
// pointing at this build's faceboothd, since verify checks the binary exists),
// scores at most 2.5 in `systemd-analyze security --offline=yes`, and still
// reaches the booth's devices (camera, GPIO, sound).
#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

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

// stdout and stderr of a shell command; *status its wait status.
std::string run(const std::string& cmd, int* status) {
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  REQUIRE(p);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  *status = ::pclose(p);
  return out;
}

// The unit with ExecStart= pointing at this build's faceboothd.
std::string unit_for_this_build(const std::string& unit_text) {
  const std::string bin = std::string(FACEBOOTH_BIN_DIR) + "/faceboothd";
  REQUIRE(fs::exists(bin));
  const std::string unit = fresh_dir("unit") + "/faceboothd.service";
  write_text(unit, std::regex_replace(unit_text, std::regex("/usr/bin/faceboothd"), bin));
  return unit;
}

bool has_line(const std::string& text, const std::string& line) {
  return ("\n" + text + "\n").find("\n" + line + "\n") != std::string::npos;
}
}  // namespace

TEST_CASE("systemd: faceboothd.service passes systemd-analyze verify", "[daemon][systemd]") {
  const std::string analyze = find_program("systemd-analyze");
  if (analyze.empty()) {
    WARN("systemd-analyze is not installed: the unit is not verified (install package systemd)");
    return;
  }
  const std::string unit_text = read_text(std::string(FACEBOOTH_SOURCE_DIR) + "/systemd/faceboothd.service");
  // The keys the booth relies on: notify and watchdog, restart, its user and groups, the sandbox, devices.
  for (const char* key : {"Type=notify", "WatchdogSec=", "Restart=on-failure", "User=facebooth",
                          "SupplementaryGroups=video gpio", "ProtectSystem=strict", "StateDirectory=facebooth",
                          "DeviceAllow=char-video4linux", "DeviceAllow=char-gpiochip"}) {
    INFO(key);
    CHECK(unit_text.find(key) != std::string::npos);
  }
  const std::string unit = unit_for_this_build(unit_text);
  int st = 0;
  const std::string out = run(analyze + " verify --man=no " + unit, &st);
  INFO(out);
  CHECK(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 0);
  // Warnings about other units on this machine are not ours; none may name ours.
  CHECK(out.find("faceboothd.service") == std::string::npos);
}

TEST_CASE("systemd: the sandbox leaves the camera, GPIO and sound reachable", "[daemon][systemd][security]") {
  const std::string u = read_text(std::string(FACEBOOTH_SOURCE_DIR) + "/systemd/faceboothd.service");
  // Device nodes: a closed list, not PrivateDevices= (which would remove them all).
  for (const char* line : {"DevicePolicy=closed", "DeviceAllow=char-video4linux rw", "DeviceAllow=char-media rw",
                           "DeviceAllow=char-dma_heap rw", "DeviceAllow=char-gpiochip rw", "DeviceAllow=char-alsa rw",
                           "SupplementaryGroups=video gpio audio", "User=facebooth"}) {
    INFO(line);
    CHECK(has_line(u, line));
  }
  CHECK_FALSE(std::regex_search(u, std::regex("\\nPrivateDevices=(yes|true|1|on)")));
  // Sockets the booth uses: unix (trigger, status, sd_notify), netlink
  // (libcamera's udev monitor), IPv4 for loopback status only.
  CHECK(has_line(u, "RestrictAddressFamilies=AF_UNIX AF_INET AF_NETLINK"));
  CHECK(has_line(u, "IPAddressDeny=any"));
  CHECK(has_line(u, "IPAddressAllow=localhost"));
  CHECK_FALSE(std::regex_search(u, std::regex("\\nPrivateNetwork=(yes|true|1|on)")));
  // W^X with GStreamer: ORC must not JIT.
  CHECK(has_line(u, "MemoryDenyWriteExecute=yes"));
  CHECK(has_line(u, "Environment=ORC_CODE=backup"));
  // No capabilities, no privileged or resource system calls.
  CHECK(has_line(u, "CapabilityBoundingSet="));
  CHECK(has_line(u, "SystemCallFilter=@system-service"));
  CHECK(has_line(u, "SystemCallFilter=~@privileged @resources"));
  CHECK(has_line(u, "UMask=0027"));
  // A user namespace that keeps the supplementary groups' device access (see the unit).
  CHECK(has_line(u, "PrivateUsers=yes"));
  CHECK(has_line(u, "ProtectProc=invisible"));
}

TEST_CASE("systemd: systemd-analyze security --offline=yes rates the unit at most 2.5", "[daemon][systemd][security]") {
  const std::string analyze = find_program("systemd-analyze");
  if (analyze.empty()) {
    WARN("systemd-analyze is not installed: the unit's exposure is not measured (install package systemd)");
    return;
  }
  const std::string unit =
      unit_for_this_build(read_text(std::string(FACEBOOTH_SOURCE_DIR) + "/systemd/faceboothd.service"));
  int st = 0;
  const std::string out = run(analyze + " security --offline=yes --no-pager " + unit, &st);
  std::smatch m;
  if (!std::regex_search(out, m, std::regex("Overall exposure level for faceboothd\\.service: ([0-9]+\\.[0-9]+)"))) {
    WARN("systemd-analyze security --offline=yes gave no exposure level (systemd older than 250?):\n" + out);
    return;
  }
  const double exposure = std::stod(m[1].str());
  INFO(out);
  std::printf("[daemon] systemd-analyze security --offline=yes faceboothd.service: %.1f\n", exposure);
  CHECK(exposure <= 2.5);
}

TEST_CASE("systemd: a supplementary group still opens a 0660 file inside a user namespace (PrivateUsers=yes)",
          "[daemon][systemd][security]") {
  // What the unit's PrivateUsers=yes rests on: systemd sets the groups, then
  // enters a user namespace in which they are unmapped ("nogroup"); the
  // kernel still checks the real group ids, so /dev/video* (root:video 0660)
  // stays open to the daemon. Here: gid 47011 (any gid; it need not exist)
  // stands for video, uid/gid 65534 for facebooth.
  const std::string setpriv = find_program("setpriv"), unshare = find_program("unshare");
  if (::geteuid() != 0 || setpriv.empty() || unshare.empty()) {
    WARN("needs root, setpriv and unshare (util-linux): the user namespace's group access is not checked");
    return;
  }
  const std::string dir = fresh_dir("userns");
  for (fs::path p = dir; p != p.root_path(); p = p.parent_path()) {
    if (p.string().find("facebooth-test-daemon-") != std::string::npos || p == fs::path(dir)) {
      fs::permissions(p, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                             fs::perms::others_read | fs::perms::others_exec);
    }
  }
  const std::string file = dir + "/device";
  write_text(file, "frame\n");
  REQUIRE(::chown(file.c_str(), 0, 47011) == 0);
  REQUIRE(::chmod(file.c_str(), 0660) == 0);
  const std::string as_booth = setpriv + " --reuid 65534 --regid 65534 ";
  int st = 0;
  // Without the group: refused (so the check below means something).
  run(as_booth + "--clear-groups " + unshare + " --user --map-current-user cat " + file, &st);
  CHECK(WEXITSTATUS(st) != 0);
  const std::string out =
      run(as_booth + "--groups 47011 " + unshare + " --user --map-current-user sh -c 'cat " + file +
              " && echo more >> " + file + " && cat /proc/self/setgroups'", &st);
  if (out.find("unshare failed") != std::string::npos || out.find("Operation not permitted") != std::string::npos) {
    WARN("user namespaces are not available here: " + out);
    return;
  }
  INFO(out);
  CHECK(WEXITSTATUS(st) == 0);
  CHECK(out.find("frame") != std::string::npos);  // read
  CHECK(read_text(file) == "frame\nmore\n");       // and written
  CHECK(out.find("deny") != std::string::npos);   // as systemd's PrivateUsers=: setgroups(2) denied
}

TEST_CASE("systemd: with the share drop-in the LAN reaches the booth, and the unit still rates at most 2.5",
          "[daemon][systemd][security][share]") {
  const std::string dropin_text = read_text(std::string(FACEBOOTH_SOURCE_DIR) + "/systemd/faceboothd-share.conf");
  REQUIRE(has_line(dropin_text, "[Service]"));
  REQUIRE(has_line(dropin_text, "IPAddressAllow=192.168.1.0/24"));
  // The drop-in is the only way in: the unit itself allows localhost alone.
  const std::string u = read_text(std::string(FACEBOOTH_SOURCE_DIR) + "/systemd/faceboothd.service");
  std::smatch m;
  std::string allow;
  const std::regex allow_line("\\nIPAddressAllow=([^\\n]*)");
  for (auto it = std::sregex_iterator(u.begin(), u.end(), allow_line); it != std::sregex_iterator(); ++it)
    allow += (*it)[1].str() + ";";
  CHECK(allow == "localhost;");
  // The docs show the same lines.
  const std::string docs = read_text(std::string(FACEBOOTH_SOURCE_DIR) + "/docs/daemon.md");
  CHECK(docs.find("[Service]\nIPAddressAllow=192.168.1.0/24\n") != std::string::npos);
  CHECK(docs.find("/etc/systemd/system/faceboothd.service.d/share.conf") != std::string::npos);
  const std::string analyze = find_program("systemd-analyze");
  if (analyze.empty()) {
    WARN("systemd-analyze is not installed: the unit with the drop-in is not measured (install package systemd)");
    return;
  }
  const std::string unit = unit_for_this_build(u);
  int st = 0;
  const std::string bare = run(analyze + " security --offline=yes --no-pager " + unit, &st);
  CHECK(bare.find("non-localhost") == std::string::npos);
  fs::create_directories(unit + ".d");
  write_text(unit + ".d/share.conf", dropin_text);
  const std::string out = run(analyze + " security --offline=yes --no-pager " + unit, &st);
  if (!std::regex_search(out, m, std::regex("Overall exposure level for faceboothd\\.service: ([0-9]+\\.[0-9]+)"))) {
    WARN("systemd-analyze security --offline=yes gave no exposure level (systemd older than 250?):\n" + out);
    return;
  }
  INFO(out);
  CHECK(out.find("IP address allow list with non-localhost entries") != std::string::npos);  // the drop-in was read
  const double exposure = std::stod(m[1].str());
  std::printf("[daemon] systemd-analyze security --offline=yes faceboothd.service + share.conf: %.1f\n", exposure);
  CHECK(exposure <= 2.5);
}
