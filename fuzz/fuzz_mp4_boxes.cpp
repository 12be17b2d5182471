// libFuzzer target: the ISO-BMFF box reader (read_mp4_boxes, pipeline/media/mp4_boxes.cpp)
// that probe() runs on every MP4/MOV for sample counts, durations and AAC priming.
#include <cmath>

#include "fuzz/fuzz_util.h"
#include "pipeline/media/internal.h"

using namespace facebooth;
using fuzz::require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzz::write_scratch("clip.mp4", std::string_view(reinterpret_cast<const char*>(data), size));
  fuzz::expect_names(path, [&] {
    const media_detail::Mp4Boxes b = media_detail::read_mp4_boxes(path, static_cast<int64_t>(size));
    for (const auto& t : {b.video, b.audio})
      if (t) require(t->samples >= 0 && std::isfinite(t->duration_s) && t->duration_s >= 0, "count and duration >= 0");
  });
  return 0;
}
