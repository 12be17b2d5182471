// Config strings of the device kinds (grammar in each class's header), and
// make_camera / make_trigger / make_status_led.
#include <linux/videodev2.h>

#include <cerrno>
#include <cmath>

#include "capture/camera.h"
#include "capture/fake_camera.h"
#include "capture/fake_trigger.h"
#include "capture/fake_v4l2_device.h"
#include "capture/gpio_trigger.h"
#include "capture/libcamera_camera.h"
#include "capture/socket_trigger.h"
#include "capture/spec_query.h"
#include "capture/status_led.h"
#include "capture/v4l2_camera.h"

namespace facebooth {

using spec::SpecQuery;

namespace {

void read_size_rate(SpecQuery& q, int& width, int& height, double& fps) {
  q.read("width", width);
  q.read("height", height);
  q.read("fps", fps);
  if (width <= 0 || height <= 0) q.fail("width and height must be > 0");
  if (!(fps > 0) || !std::isfinite(fps)) q.fail("fps must be > 0");
}

V4l2CameraOptions read_v4l2(SpecQuery& q) {
  V4l2CameraOptions o;
  o.device = q.where;
  if (o.device.empty()) q.fail("no device after 'v4l2:' (e.g. v4l2:/dev/video0)");
  read_size_rate(q, o.width, o.height, o.fps);
  if (const std::string* f = q.get("format")) {
    if (*f == "yuyv") {
      o.format = V4l2CameraOptions::Format::Yuyv;
    } else if (*f == "mjpeg") {
      o.format = V4l2CameraOptions::Format::Mjpeg;
    } else {
      q.fail("format: '" + *f + "' is neither 'yuyv' nor 'mjpeg'");
    }
  }
  q.read("buffers", o.buffers);
  return o;
}

// Splits "<chip>:<offset>" at the last ':' (a chip path has none, but be kind).
void read_line(SpecQuery& q, const std::string& spec, std::string& chip, unsigned& offset) {
  const size_t colon = q.where.rfind(':');
  if (colon == std::string::npos || colon == 0) q.fail("expected gpio:<chip>:<offset>, e.g. gpio:gpiochip0:17");
  chip = q.where.substr(0, colon);
  offset = spec::number<unsigned>(q.where.substr(colon + 1), spec, "offset");
}

}  // namespace

V4l2CameraOptions parse_v4l2_camera_spec(const std::string& spec) {
  SpecQuery q(spec, "v4l2:");
  V4l2CameraOptions o = read_v4l2(q);
  q.finish();
  return o;
}

LibcameraCameraOptions parse_libcamera_camera_spec(const std::string& spec) {
  SpecQuery q(spec, "libcamera:");
  LibcameraCameraOptions o;
  o.id = q.where;
  read_size_rate(q, o.width, o.height, o.fps);
  q.read("buffers", o.buffers);
  q.finish();
  return o;
}

GpioTriggerOptions parse_gpio_trigger_spec(const std::string& spec) {
  SpecQuery q(spec, "gpio:");
  GpioTriggerOptions o;
  read_line(q, spec, o.chip, o.offset);
  q.read_bool("active_low", o.active_low);
  q.read("debounce_ms", o.debounce_ms);
  if (o.debounce_ms < 0) q.fail("debounce_ms must be >= 0");
  if (const std::string* b = q.get("bias")) {
    if (*b == "as-is") {
      o.bias = GpioBias::AsIs;
    } else if (*b == "pull-up") {
      o.bias = GpioBias::PullUp;
    } else if (*b == "pull-down") {
      o.bias = GpioBias::PullDown;
    } else if (*b == "disabled") {
      o.bias = GpioBias::Disabled;
    } else {
      q.fail("bias: '" + *b + "' is not one of as-is, pull-up, pull-down, disabled");
    }
  }
  q.finish();
  return o;
}

StatusLedOptions parse_status_led_spec(const std::string& spec) {
  SpecQuery q(spec, "gpio:");
  StatusLedOptions o;
  read_line(q, spec, o.chip, o.offset);
  q.read_bool("active_low", o.active_low);
  q.read("blink_ms", o.blink_ms);
  if (o.blink_ms < 20) q.fail("blink_ms must be >= 20");
  q.finish();
  return o;
}

SocketTriggerOptions parse_socket_trigger_spec(const std::string& spec) {
  SpecQuery q(spec, "socket:");
  SocketTriggerOptions o;
  o.path = q.where;
  if (o.path.empty()) q.fail("no path after 'socket:' (e.g. socket:/run/facebooth/trigger.sock)");
  q.read_bool("sigusr1", o.sigusr1);
  q.finish();
  return o;
}

// "v4l2-fake:/dev/video9?<v4l2 keys>&offer=yuyv,mjpeg&rates=30,15&unplug=N&
// drop=..&eagain=..&corrupt=..&open_error=busy|noent": a V4l2Camera over a
// FakeV4l2Device, for the daemon's tests (its errors say "v4l2:/dev/video9").
std::unique_ptr<Camera> make_fake_v4l2_camera(const std::string& spec) {
  SpecQuery q(spec, "v4l2-fake:");
  V4l2CameraOptions o = read_v4l2(q);
  FakeV4l2Script s;
  if (const std::string* offer = q.get("offer")) {
    for (const auto f : spec::split(*offer, ',')) {
      if (f == "yuyv") {
        s.formats.push_back(V4L2_PIX_FMT_YUYV);
      } else if (f == "mjpeg") {
        s.formats.push_back(V4L2_PIX_FMT_MJPEG);
      } else {
        q.fail("offer: '" + std::string(f) + "' is neither 'yuyv' nor 'mjpeg'");
      }
    }
  }
  std::vector<int64_t> rates;
  q.read_list("rates", rates);
  if (!rates.empty()) s.rates.assign(rates.begin(), rates.end());
  for (const int r : s.rates) {
    if (r <= 0) q.fail("rates must be > 0");
  }
  q.read("unplug", s.unplug_after);
  q.read_list("drop", s.drop);
  q.read_list("eagain", s.eagain);
  q.read_list("corrupt", s.corrupt);
  if (const std::string* e = q.get("open_error")) {
    if (*e == "busy") {
      s.open_error = EBUSY;
    } else if (*e == "noent") {
      s.open_error = ENOENT;
    } else {
      q.fail("open_error: '" + *e + "' is neither 'busy' nor 'noent'");
    }
  }
  q.finish();
  return std::make_unique<V4l2Camera>(o, std::make_unique<FakeV4l2Device>(s));
}

std::unique_ptr<Camera> make_camera(const std::string& spec) {
  if (spec.rfind("file:", 0) == 0) return std::make_unique<FakeCamera>(parse_fake_camera_spec(spec));
  if (spec.rfind("v4l2:", 0) == 0) return std::make_unique<V4l2Camera>(parse_v4l2_camera_spec(spec));
  if (spec.rfind("v4l2-fake:", 0) == 0) return make_fake_v4l2_camera(spec);
  if (spec.rfind("libcamera:", 0) == 0) return std::make_unique<LibcameraCamera>(parse_libcamera_camera_spec(spec));
  throw Error(spec, "unknown camera kind (known: file:, v4l2:, v4l2-fake:, libcamera:)");
}

std::unique_ptr<Trigger> make_trigger(const std::string& spec) {
  if (spec.rfind("script:", 0) == 0) return std::make_unique<FakeTrigger>(load_trigger_script(spec.substr(7)));
  if (spec.rfind("gpio:", 0) == 0) return std::make_unique<GpioTrigger>(parse_gpio_trigger_spec(spec));
  if (spec.rfind("socket:", 0) == 0) return std::make_unique<SocketTrigger>(parse_socket_trigger_spec(spec));
  throw Error(spec, "unknown trigger kind (known: script:, gpio:, socket:)");
}

void check_trigger_spec(const std::string& spec) {
  if (spec.rfind("script:", 0) == 0) {
    (void)load_trigger_script(spec.substr(7));
  } else if (spec.rfind("gpio:", 0) == 0) {
    (void)parse_gpio_trigger_spec(spec);
  } else if (spec.rfind("socket:", 0) == 0) {
    (void)parse_socket_trigger_spec(spec);
  } else {
    (void)make_trigger(spec);  // the unknown-kind Error
  }
}

std::unique_ptr<StatusLed> make_status_led(const std::string& spec) {
  return std::make_unique<StatusLed>(parse_status_led_spec(spec));
}

}  // namespace facebooth
