// faceboothd: names that become file names (job ids, take and output names).
//
// Contract: is_safe_name(name) is true for 1..128 bytes of [A-Za-z0-9._-]
// not starting with '.': never empty, "/", "..", NUL, a control character,
// a hidden file or a name the shell or the journal would mangle. Every name
// the daemon puts in a path passes it: job ids are made by the daemon
// (new_job_id, "take-YYYYmmdd-HHMMSS-N") and checked again where a job
// record read from disk brings one back (load_job, job_path), so a
// hand-edited or corrupt record cannot make the daemon write outside its
// jobs/, takes/ and output folders.
// check_safe_name throws Error("<subject>: <what> '<name>' is not a safe
// file name (<why>)"), the name printed with control bytes as \xNN so the
// message stays one line.
#pragma once

#include <string>
#include <string_view>

namespace facebooth::daemon {

constexpr size_t kMaxNameLength = 128;

bool is_safe_name(std::string_view name);
void check_safe_name(const std::string& name, const std::string& what, const std::string& subject);

}  // namespace facebooth::daemon
