#pragma once
// A test booth for the faceboothd tests: one folder holding the daemon's
// config, the scripted button, its state and output folders and its log —
// the set-up the integration tests (test_daemon_run, test_daemon_signals) and
// the in-process fault tests (test_daemon_faults) share.
//
//   <dir>/faceboothd.toml   [camera] spec, [trigger] spec = "script:<dir>/presses.txt",
//                           [targets] folders = [target], [paths] output/state, then `extra`
//   <dir>/presses.txt       the button (capture/fake_trigger.h script)
//   <dir>/state, <dir>/output, <dir>/faceboothd.log
#include <string>

namespace facebooth::test {

struct Booth {
  std::string dir, config, state, output, log, script;
};

// Writes the config and the press script into `dir` (made if needed).
Booth booth_in(const std::string& dir, const std::string& camera, const std::string& target,
               const std::string& presses, const std::string& extra);
// The same in a fresh folder `name` (fresh_dir).
Booth write_booth(const std::string& name, const std::string& camera, const std::string& target,
                  const std::string& presses, const std::string& extra);
// The usual booth: the 320x320, 90-frame fixture's source as a real-time
// camera, its prepared target, no sound (`extra` follows "[replay]\naudio = "none"").
Booth fixture_booth(const std::string& name, const std::string& presses, const std::string& extra = "");

}  // namespace facebooth::test
