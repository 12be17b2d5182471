#include "tests/daemon/booth.h"

#include "tests/daemon/daemon_test_util.h"

namespace facebooth::test {

Booth booth_in(const std::string& dir, const std::string& camera, const std::string& target,
               const std::string& presses, const std::string& extra) {
  Booth b;
  b.dir = dir;
  b.state = b.dir + "/state";
  b.output = b.dir + "/output";
  b.log = b.dir + "/faceboothd.log";
  b.script = b.dir + "/presses.txt";
  b.config = b.dir + "/faceboothd.toml";
  write_text(b.script, presses);
  write_text(b.config, "[camera]\nspec = \"" + camera + "\"\n[trigger]\nspec = \"script:" + b.script +
                           "\"\n[targets]\nfolders = [\"" + target + "\"]\n[paths]\noutput = \"" + b.output +
                           "\"\nstate = \"" + b.state + "\"\n" + extra);
  return b;
}

Booth write_booth(const std::string& name, const std::string& camera, const std::string& target,
                  const std::string& presses, const std::string& extra) {
  return booth_in(fresh_dir(name), camera, target, presses, extra);
}

Booth fixture_booth(const std::string& name, const std::string& presses, const std::string& extra) {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  return write_booth(name, "file:" + clips.source + "?pace=real", clips.prepared, presses,
                     "[replay]\naudio = \"none\"\n" + extra);
}

}  // namespace facebooth::test
