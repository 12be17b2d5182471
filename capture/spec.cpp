// Config strings -> cameras and triggers (grammar in fake_camera.h, trigger.h;
// the device kinds' parsers are in spec_devices.cpp).
#include <charconv>
#include <cmath>
#include <string_view>

#include "capture/camera.h"
#include "capture/fake_camera.h"
#include "capture/fake_trigger.h"
#include "capture/spec_query.h"
#include "capture/trigger.h"
#include "pipeline/common/error.h"

namespace facebooth {

using spec::number;
using spec::split;

const char* to_string(CameraResult::Status s) {
  switch (s) {
    case CameraResult::Status::Frame: return "frame";
    case CameraResult::Status::Timeout: return "timeout";
    case CameraResult::Status::EndOfStream: return "end of stream";
    case CameraResult::Status::Error: return "error";
  }
  return "?";
}

const char* to_string(TriggerEvent::Kind k) { return k == TriggerEvent::Kind::Press ? "press" : "release"; }

FakeCameraOptions parse_fake_camera_spec(const std::string& spec) {
  constexpr std::string_view scheme = "file:";
  if (spec.compare(0, scheme.size(), scheme) != 0) throw Error(spec, "a fake camera spec starts with 'file:'");
  const std::string_view rest = std::string_view(spec).substr(scheme.size());
  const size_t q = rest.find('?');
  FakeCameraOptions o;
  o.source = std::string(rest.substr(0, q));
  if (o.source.empty()) throw Error(spec, "no file or folder after 'file:'");
  if (q == std::string_view::npos) return o;

  for (const std::string_view item : split(rest.substr(q + 1), '&')) {
    if (item.empty()) continue;  // "a=1&&b=2", a trailing '&'
    const size_t eq = item.find('=');
    if (eq == std::string_view::npos) throw Error(spec, "'" + std::string(item) + "' is not key=value");
    const std::string_view key = item.substr(0, eq);
    const std::string_view value = item.substr(eq + 1);
    if (key == "pace") {
      if (value == "real") {
        o.pace = FakeCameraOptions::Pace::Real;
      } else if (value == "fast") {
        o.pace = FakeCameraOptions::Pace::Fast;
      } else {
        throw Error(spec, "pace: '" + std::string(value) + "' is neither 'real' nor 'fast'");
      }
    } else if (key == "fps") {
      o.fps = number<double>(value, spec, key);
      if (!(o.fps > 0) || !std::isfinite(o.fps)) throw Error(spec, "fps must be > 0");
    } else if (key == "loop") {
      if (value != "0" && value != "1") throw Error(spec, "loop: '" + std::string(value) + "' is neither 0 nor 1");
      o.loop = value == "1";
    } else if (key == "drop") {
      o.drop.clear();
      for (const auto i : split(value, ',')) o.drop.push_back(number<int64_t>(i, spec, key));
    } else if (key == "drop_every") {
      o.drop_every = number<int64_t>(value, spec, key);
    } else if (key == "stall") {
      o.stalls.clear();
      for (const auto one : split(value, ',')) {
        const size_t colon = one.find(':');
        if (colon == std::string_view::npos) throw Error(spec, "stall: '" + std::string(one) + "' is not <frame>:<seconds>");
        o.stalls.push_back({number<int64_t>(one.substr(0, colon), spec, key),
                            number<double>(one.substr(colon + 1), spec, key)});
      }
    } else if (key == "disconnect") {
      o.disconnect_after = number<int64_t>(value, spec, key);
    } else {
      throw Error(spec, "unknown option '" + std::string(key) +
                            "' (known: pace, fps, loop, drop, drop_every, stall, disconnect)");
    }
  }
  return o;
}

}  // namespace facebooth
