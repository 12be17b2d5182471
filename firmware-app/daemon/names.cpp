// faceboothd: safe file names (names.h).
#include "firmware-app/daemon/names.h"

#include <cstdio>

#include "pipeline/common/error.h"

namespace facebooth::daemon {

namespace {

bool allowed(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' ||
         c == '-';
}

// Why `name` is not safe, or "" when it is.
std::string problem(std::string_view name) {
  if (name.empty()) return "empty";
  if (name.size() > kMaxNameLength) return "longer than " + std::to_string(kMaxNameLength) + " bytes";
  if (name == "." || name == "..") return "a folder reference";
  if (name.find('/') != std::string_view::npos) return "contains '/'";
  if (name.find('\0') != std::string_view::npos) return "contains a NUL byte";
  if (name.front() == '.') return "starts with '.'";
  for (const char c : name) {
    if (!allowed(c)) return "only letters, digits, '.', '_' and '-' are allowed";
  }
  return {};
}

std::string printable(std::string_view name) {
  std::string out;
  for (const char c : name.substr(0, kMaxNameLength)) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u >= 0x7f || c == '\'' || c == '\\') {
      char b[8];
      std::snprintf(b, sizeof b, "\\x%02x", u);
      out += b;
    } else {
      out += c;
    }
  }
  if (name.size() > kMaxNameLength) out += "...";
  return out;
}

}  // namespace

bool is_safe_name(std::string_view name) { return problem(name).empty(); }

void check_safe_name(const std::string& name, const std::string& what, const std::string& subject) {
  const std::string why = problem(name);
  if (!why.empty()) throw Error(subject, what + " '" + printable(name) + "' is not a safe file name (" + why + ")");
}

}  // namespace facebooth::daemon
