// faceboothd's log lines: native journal entries under systemd, plain stderr otherwise.
//
// Contract:
// - log_line(priority, take, message): when stderr is the journal — systemd
//   sets $JOURNAL_STREAM to "<st_dev>:<st_ino>" of the stream it connected
//   the service's stdout/stderr to, and fstat(2) of fd 2 matches it
//   (systemd.exec(5)) — one journal entry (sd_journal_sendv) with the fields
//   of journal_fields(): MESSAGE, PRIORITY (syslog 0..7: LOG_ERR for errors,
//   LOG_WARNING, LOG_INFO), SYSLOG_IDENTIFIER=faceboothd and TAKE_ID when
//   `take` is not empty, so `journalctl -u faceboothd -p err` or
//   `journalctl TAKE_ID=take-…` select them. If sending fails, or stderr is
//   anything else (a terminal, a file, a test's pipe), the line
//   "faceboothd: <message>" goes to stderr as before.
// - journal_stream_matches(env, fd): the test above for any fd (tests).
// Thread safety: log_line may be called from any thread.
#pragma once

#include <string>
#include <vector>

namespace facebooth::daemon {

std::vector<std::string> journal_fields(int priority, const std::string& take, const std::string& message);
bool journal_stream_matches(const char* journal_stream, int fd);
void log_line(int priority, const std::string& take, const std::string& message);

}  // namespace facebooth::daemon
