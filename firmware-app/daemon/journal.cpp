// faceboothd's log lines: sd_journal_sendv under systemd, stderr otherwise (journal.h).
#include "firmware-app/daemon/journal.h"

#include <sys/stat.h>
#include <sys/uio.h>
#include <systemd/sd-journal.h>

#include <cinttypes>
#include <cstdio>
#include <cstdlib>

namespace facebooth::daemon {

std::vector<std::string> journal_fields(int priority, const std::string& take, const std::string& message) {
  std::vector<std::string> f{"MESSAGE=faceboothd: " + message, "PRIORITY=" + std::to_string(priority),
                             "SYSLOG_IDENTIFIER=faceboothd"};
  if (!take.empty()) f.push_back("TAKE_ID=" + take);
  return f;
}

bool journal_stream_matches(const char* journal_stream, int fd) {
  if (!journal_stream || !*journal_stream) return false;
  uintmax_t dev = 0, ino = 0;
  char end = 0;
  if (std::sscanf(journal_stream, "%" SCNuMAX ":%" SCNuMAX "%c", &dev, &ino, &end) != 2) return false;
  struct stat st {};
  if (::fstat(fd, &st) != 0) return false;
  return static_cast<uintmax_t>(st.st_dev) == dev && static_cast<uintmax_t>(st.st_ino) == ino;
}

void log_line(int priority, const std::string& take, const std::string& message) {
  // stderr does not change under a running daemon: decided once.
  static const bool to_journal = journal_stream_matches(std::getenv("JOURNAL_STREAM"), 2);
  if (to_journal) {
    const std::vector<std::string> fields = journal_fields(priority, take, message);
    std::vector<iovec> iov;
    for (const auto& f : fields) iov.push_back({const_cast<char*>(f.data()), f.size()});
    if (sd_journal_sendv(iov.data(), static_cast<int>(iov.size())) >= 0) return;
  }
  std::fprintf(stderr, "faceboothd: %s\n", message.c_str());
}

}  // namespace facebooth::daemon
