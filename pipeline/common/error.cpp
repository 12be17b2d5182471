#include "pipeline/common/error.h"

#include <algorithm>

namespace facebooth {

namespace {
// Errors are one line: a newline inside a message would split log records.
std::string one_line(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  return s;
}
}  // namespace

Error::Error(const std::string& message) : std::runtime_error(one_line(message)) {}
Error::Error(const std::string& subject, const std::string& problem)
    : std::runtime_error(one_line(subject + ": " + problem)) {}

}  // namespace facebooth
