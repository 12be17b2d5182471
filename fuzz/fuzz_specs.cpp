// libFuzzer target: the device spec strings (capture/spec.cpp, capture/spec_devices.cpp)
// and the fake trigger's script (capture/fake_trigger.cpp). The same bytes go
// to every parser, behind each scheme, so the fuzzer needs not find the scheme.
// Nothing here opens a device: only the parse_* functions and the fake V4L2
// camera (a scripted device in memory) are called.
#include "capture/camera.h"
#include "capture/fake_camera.h"
#include "capture/fake_trigger.h"
#include "capture/gpio_trigger.h"
#include "capture/libcamera_camera.h"
#include "capture/socket_trigger.h"
#include "capture/status_led.h"
#include "capture/v4l2_camera.h"
#include "fuzz/fuzz_util.h"

using namespace facebooth;
using fuzz::require;

namespace {
template <typename F>
void one(const std::string& spec, F&& f) {
  try {
    f(spec);
  } catch (const Error&) {
    // Errors name the spec, which may itself hold a newline (made a space): not checked here.
  } catch (const std::exception& e) {
    fuzz::finding(std::string("exception other than facebooth::Error: ") + e.what());
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string rest(reinterpret_cast<const char*>(data), size);
  one("file:" + rest, [](const std::string& s) { (void)parse_fake_camera_spec(s); });
  one("file:" + rest, [](const std::string& s) { (void)make_camera(s); });  // FakeCamera checks its options
  one("v4l2:" + rest, [](const std::string& s) { (void)parse_v4l2_camera_spec(s); });
  one("v4l2-fake:" + rest, [](const std::string& s) { (void)make_camera(s); });
  one("libcamera:" + rest, [](const std::string& s) { (void)parse_libcamera_camera_spec(s); });
  one("gpio:" + rest, [](const std::string& s) { (void)parse_gpio_trigger_spec(s); });
  one("gpio:" + rest, [](const std::string& s) { (void)parse_status_led_spec(s); });
  one("socket:" + rest, [](const std::string& s) { (void)parse_socket_trigger_spec(s); });
  one(rest, [](const std::string& s) { (void)parse_trigger_script(s, "script"); });
  return 0;
}
