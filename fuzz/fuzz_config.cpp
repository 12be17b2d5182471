// libFuzzer target: faceboothd's TOML config (parse_config, firmware-app/daemon/config.cpp,
// toml++ underneath) and the status.listen endpoint grammar.
#include "firmware-app/daemon/config.h"
#include "fuzz/fuzz_util.h"

using namespace facebooth;
using fuzz::require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  fuzz::expect_names("fuzz.toml", [&] {
    const daemon::Config c = daemon::parse_config(text, "fuzz.toml");
    require(!c.targets.empty() && !c.camera.empty() && !c.trigger.empty(), "required keys present");
    require(c.crf >= 0 && c.crf <= 51, "crf in range");
    require(c.track_queue_frames >= 1, "queue >= 1");
    require(c.take_length_s >= 0 && c.take_length_s <= 600, "take length in range");
  });
  fuzz::expect_names("listen", [&] { (void)daemon::parse_status_endpoint(text, "listen"); });
  return 0;
}
