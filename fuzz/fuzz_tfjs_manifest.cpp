// libFuzzer target: the TF.js weights manifest and its shard
// (read_tfjs_weights, pipeline/identity/tfjs_weights.cpp), which
// `facebooth model descriptor` converts. Input: <u16 length><manifest JSON><shard bytes>;
// the shard is the file "w.bin" beside the manifest.
#include <cmath>

#include "fuzz/fuzz_util.h"
#include "pipeline/identity/tfjs_weights.h"

using namespace facebooth;
using fuzz::require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string_view in(reinterpret_cast<const char*>(data), size);
  const std::string_view manifest = fuzz::take_part(in);
  const std::string path = fuzz::write_scratch("manifest.json", manifest);
  fuzz::write_scratch("w.bin", in);
  try {
    for (const auto& t : identity_internal::read_tfjs_weights(fuzz::scratch_dir(), "manifest.json")) {
      size_t n = 1;
      for (int d : t.shape) {
        require(d >= 0, "dimensions >= 0");
        n *= static_cast<size_t>(d);
      }
      require(n == t.values.size(), "as many values as the shape says");
    }
  } catch (const Error& e) {
    // Names the manifest, or the shard(s) for a size mismatch.
    const std::string m = e.what();
    if (m.find(fuzz::scratch_dir()) == std::string::npos) fuzz::finding("error names no file: " + m);
  } catch (const std::exception& e) {
    fuzz::finding(std::string("exception other than facebooth::Error: ") + e.what());
  }
  return 0;
}
