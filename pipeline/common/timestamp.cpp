// Local time as ISO 8601 (timestamp.h).
#include "pipeline/common/timestamp.h"

#include <ctime>

namespace facebooth {

std::string now_iso8601() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  localtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S%z", &tm);
  return buf;
}

}  // namespace facebooth
