// faceboothd's journal lines (firmware-app/daemon/journal.h): the fields, and
// when stderr counts as the journal ($JOURNAL_STREAM = st_dev:st_ino of fd 2).
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <syslog.h>
#include <unistd.h>

#include <string>
#include <vector>

#include "firmware-app/daemon/journal.h"
#include "tests/daemon/daemon_test_util.h"

using namespace facebooth::daemon;

TEST_CASE("journal: fields of an entry with PRIORITY and TAKE_ID", "[daemon][journal]") {
  CHECK(journal_fields(LOG_ERR, "take-20261219-190000-1", "error: camera failed") ==
        std::vector<std::string>{"MESSAGE=faceboothd: error: camera failed", "PRIORITY=3",
                                 "SYSLOG_IDENTIFIER=faceboothd", "TAKE_ID=take-20261219-190000-1"});
  CHECK(journal_fields(LOG_INFO, "", "state idle") ==
        std::vector<std::string>{"MESSAGE=faceboothd: state idle", "PRIORITY=6", "SYSLOG_IDENTIFIER=faceboothd"});
}

TEST_CASE("journal: stderr is the journal only when JOURNAL_STREAM names its device and inode", "[daemon][journal]") {
  const std::string file = facebooth::test::fresh_dir("journal") + "/stream";
  const int fd = ::open(file.c_str(), O_CREAT | O_WRONLY | O_CLOEXEC, 0600);
  REQUIRE(fd >= 0);
  struct stat st {};
  REQUIRE(::fstat(fd, &st) == 0);
  const std::string mine = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
  CHECK(journal_stream_matches(mine.c_str(), fd));
  CHECK_FALSE(journal_stream_matches((std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino + 1)).c_str(), fd));
  CHECK_FALSE(journal_stream_matches((mine + "x").c_str(), fd));
  CHECK_FALSE(journal_stream_matches("", fd));
  CHECK_FALSE(journal_stream_matches(nullptr, fd));
  CHECK_FALSE(journal_stream_matches("garbage", fd));
  CHECK_FALSE(journal_stream_matches(mine.c_str(), -1));
  ::close(fd);
}
