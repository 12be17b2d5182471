// libFuzzer target: the key-frame file (load_keyframes, pipeline/track/track_file.cpp),
// `facebooth track --keyframes K.json`.
#include <cmath>

#include "fuzz/fuzz_util.h"
#include "pipeline/track/track.h"

using namespace facebooth;
using fuzz::require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzz::write_scratch("keys.json", std::string_view(reinterpret_cast<const char*>(data), size));
  fuzz::expect_names(path, [&] {
    for (const Keyframe& k : load_keyframes(path)) {
      require(k.frame >= 0, "key frame index >= 0");
      for (const auto& p : k.landmarks) require(std::isfinite(p.x) && std::isfinite(p.y), "landmarks finite");
    }
  });
  return 0;
}
