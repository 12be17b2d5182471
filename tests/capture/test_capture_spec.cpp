// Config strings: the fake camera's spec, make_camera, make_trigger.
#include <catch2/catch.hpp>

#include <fstream>

#include "capture/fake_camera.h"
#include "capture/fake_trigger.h"
#include "capture/gpio_trigger.h"
#include "capture/libcamera_camera.h"
#include "capture/socket_trigger.h"
#include "capture/status_led.h"
#include "capture/v4l2_camera.h"
#include "capture_test_util.h"
#include "pipeline/common/error.h"

using namespace facebooth;
using namespace facebooth::test;

TEST_CASE("The documented fake camera spec parses to its options") {
  const auto o = parse_fake_camera_spec("file:clip.mp4?pace=real&loop=1&drop=5,9&stall=10:0.5&disconnect=30");
  CHECK(o.source == "clip.mp4");
  CHECK(o.pace == FakeCameraOptions::Pace::Real);
  CHECK(o.loop);
  CHECK(o.drop == std::vector<int64_t>{5, 9});
  REQUIRE(o.stalls.size() == 1);
  CHECK(o.stalls[0].at == 10);
  CHECK(o.stalls[0].seconds == 0.5);
  CHECK(o.disconnect_after == 30);

  const auto d = parse_fake_camera_spec("file:/data/frames");
  CHECK(d.source == "/data/frames");
  CHECK(d.pace == FakeCameraOptions::Pace::Real);
  CHECK_FALSE(d.loop);
  CHECK(d.disconnect_after < 0);

  const auto f = parse_fake_camera_spec("file:a.avi?pace=fast&fps=12.5&drop_every=3&stall=1:0.1,4:2&");
  CHECK(f.pace == FakeCameraOptions::Pace::Fast);
  CHECK(f.fps == 12.5);
  CHECK(f.drop_every == 3);
  CHECK(f.stalls.size() == 2);
  CHECK(f.stalls[1].seconds == 2);
}

TEST_CASE("Bad fake camera specs are one-line Errors naming the spec and key") {
  CHECK_THROWS_MATCHES(parse_fake_camera_spec("file:a.mp4?speed=2"), Error,
                       Catch::Message("file:a.mp4?speed=2: unknown option 'speed' (known: pace, fps, loop, drop, "
                                      "drop_every, stall, disconnect)"));
  CHECK_THROWS_MATCHES(parse_fake_camera_spec("file:a.mp4?drop=5,x"), Error,
                       Catch::Message("file:a.mp4?drop=5,x: drop: 'x' is not a number"));
  CHECK_THROWS_MATCHES(parse_fake_camera_spec("file:a.mp4?stall=10"), Error,
                       Catch::Message("file:a.mp4?stall=10: stall: '10' is not <frame>:<seconds>"));
  CHECK_THROWS_MATCHES(parse_fake_camera_spec("file:a.mp4?pace=slow"), Error,
                       Catch::Message("file:a.mp4?pace=slow: pace: 'slow' is neither 'real' nor 'fast'"));
  CHECK_THROWS_MATCHES(parse_fake_camera_spec("file:?loop=1"), Error,
                       Catch::Message("file:?loop=1: no file or folder after 'file:'"));
  CHECK_THROWS_AS(parse_fake_camera_spec("file:a.mp4?loop"), Error);
  CHECK_THROWS_AS(parse_fake_camera_spec("file:a.mp4?fps=0"), Error);
  // Values the grammar accepts but the options reject, at construction.
  CHECK_THROWS_MATCHES(make_camera("file:a.mp4?drop_every=-2"), Error,
                       Catch::Message("fake:a.mp4: drop_every must be >= 0"));
  CHECK_THROWS_MATCHES(make_camera("usb:/dev/video0"), Error,
                       Catch::Message("usb:/dev/video0: unknown camera kind (known: file:, v4l2:, v4l2-fake:, libcamera:)"));
}

TEST_CASE("make_camera builds a working fake from a spec, opening nothing until start()") {
  TempDir tmp;
  write_image_folder(tmp.path(), 4);
  auto cam = make_camera("file:" + tmp.str() + "?pace=fast&drop=1");
  CHECK(cam->description() == "fake:" + tmp.str());
  cam->start();
  const CameraResult a = cam->next(1s), b = cam->next(1s);
  REQUIRE((a.has_frame() && b.has_frame()));
  CHECK(a.frame.index == 0);
  CHECK(b.frame.index == 2);
  auto missing = make_camera("file:" + tmp.str() + "/nothing-here");  // fine: nothing opened yet
  CHECK_THROWS_AS(missing->start(), Error);
}

TEST_CASE("make_trigger builds a fake trigger from script:<file>") {
  TempDir tmp;
  const std::string path = (tmp.path() / "t.txt").string();
  std::ofstream(path) << "0 press\n";
  auto trig = make_trigger("script:" + path);
  CHECK(trig->description() == "script:" + path);
  const auto e = trig->wait(1s);
  REQUIRE(e);
  CHECK(e->kind == TriggerEvent::Kind::Press);
  CHECK_THROWS_MATCHES(make_trigger("button:17"), Error,
                       Catch::Message("button:17: unknown trigger kind (known: script:, gpio:, socket:)"));
}

TEST_CASE("Device specs parse to their options, with documented defaults") {
  const auto v = parse_v4l2_camera_spec("v4l2:/dev/video0?width=1280&height=720&fps=29.97&format=mjpeg&buffers=6");
  CHECK(v.device == "/dev/video0");
  CHECK(v.width == 1280);
  CHECK(v.height == 720);
  CHECK(v.fps == 29.97);
  CHECK(v.format == V4l2CameraOptions::Format::Mjpeg);
  CHECK(v.buffers == 6);
  const auto vd = parse_v4l2_camera_spec("v4l2:/dev/video2");
  CHECK((vd.width == 640 && vd.height == 480 && vd.fps == 30 && vd.buffers == 4));
  CHECK(vd.format == V4l2CameraOptions::Format::Yuyv);

  const auto l = parse_libcamera_camera_spec("libcamera:/base/soc/i2c0mux/i2c@1/imx219@10?width=1920&height=1080&fps=25");
  CHECK(l.id == "/base/soc/i2c0mux/i2c@1/imx219@10");
  CHECK((l.width == 1920 && l.height == 1080 && l.fps == 25));
  CHECK(parse_libcamera_camera_spec("libcamera:").id.empty());

  const auto g = parse_gpio_trigger_spec("gpio:gpiochip0:17?active_low=1&debounce_ms=30&bias=pull-up");
  CHECK(g.chip == "gpiochip0");
  CHECK(g.offset == 17);
  CHECK(g.active_low);
  CHECK(g.debounce_ms == 30);
  CHECK(g.bias == GpioBias::PullUp);
  const auto gp = parse_gpio_trigger_spec("gpio:/dev/gpiochip1:4");
  CHECK(gp.chip == "/dev/gpiochip1");
  CHECK(gp.offset == 4);
  CHECK_FALSE(gp.active_low);
  CHECK(gp.debounce_ms == 30);

  const auto led = parse_status_led_spec("gpio:gpiochip0:27?blink_ms=400&active_low=1");
  CHECK((led.chip == "gpiochip0" && led.offset == 27 && led.blink_ms == 400 && led.active_low));

  const auto s = parse_socket_trigger_spec("socket:/run/facebooth/trigger.sock");
  CHECK(s.path == "/run/facebooth/trigger.sock");
  CHECK_FALSE(s.sigusr1);
  CHECK(parse_socket_trigger_spec("socket:/tmp/t.sock?sigusr1=1").sigusr1);
}

TEST_CASE("Malformed device specs are one-line Errors naming the spec") {
  const auto message = [](auto&& f) -> std::string {
    try {
      f();
    } catch (const Error& e) {
      return e.what();
    }
    return "no error";
  };
  CHECK(message([] { parse_v4l2_camera_spec("v4l2:/dev/video0?width=wide"); }) ==
        "v4l2:/dev/video0?width=wide: width: 'wide' is not a number");
  CHECK(message([] { parse_v4l2_camera_spec("v4l2:/dev/video0?format=h264"); }) ==
        "v4l2:/dev/video0?format=h264: format: 'h264' is neither 'yuyv' nor 'mjpeg'");
  CHECK(message([] { parse_v4l2_camera_spec("v4l2:/dev/video0?fps=0"); }) == "v4l2:/dev/video0?fps=0: fps must be > 0");
  CHECK(message([] { parse_v4l2_camera_spec("v4l2:/dev/video0?exposure=3"); }) ==
        "v4l2:/dev/video0?exposure=3: unknown option 'exposure' (known: buffers, format, fps, height, width)");
  CHECK(message([] { parse_v4l2_camera_spec("v4l2:?width=640"); }) ==
        "v4l2:?width=640: no device after 'v4l2:' (e.g. v4l2:/dev/video0)");
  CHECK(message([] { parse_v4l2_camera_spec("v4l2:/dev/video0?width"); }) ==
        "v4l2:/dev/video0?width: 'width' is not key=value");
  CHECK(message([] { parse_gpio_trigger_spec("gpio:gpiochip0"); }) ==
        "gpio:gpiochip0: expected gpio:<chip>:<offset>, e.g. gpio:gpiochip0:17");
  CHECK(message([] { parse_gpio_trigger_spec("gpio:gpiochip0:x"); }) == "gpio:gpiochip0:x: offset: 'x' is not a number");
  CHECK(message([] { parse_gpio_trigger_spec("gpio:gpiochip0:17?active_low=yes"); }) ==
        "gpio:gpiochip0:17?active_low=yes: active_low: 'yes' is neither 0 nor 1");
  CHECK(message([] { parse_gpio_trigger_spec("gpio:gpiochip0:17?bias=up"); }) ==
        "gpio:gpiochip0:17?bias=up: bias: 'up' is not one of as-is, pull-up, pull-down, disabled");
  CHECK(message([] { parse_gpio_trigger_spec("gpio:gpiochip0:17?debounce_ms=-5"); }) ==
        "gpio:gpiochip0:17?debounce_ms=-5: debounce_ms must be >= 0");
  CHECK(message([] { parse_status_led_spec("gpio:gpiochip0:27?blink_ms=5"); }) ==
        "gpio:gpiochip0:27?blink_ms=5: blink_ms must be >= 20");
  CHECK(message([] { parse_socket_trigger_spec("socket:"); }) ==
        "socket:: no path after 'socket:' (e.g. socket:/run/facebooth/trigger.sock)");
  CHECK(message([] { make_camera("v4l2-fake:/dev/video9?offer=rgb"); }) ==
        "v4l2-fake:/dev/video9?offer=rgb: offer: 'rgb' is neither 'yuyv' nor 'mjpeg'");
  CHECK(message([] { make_camera("libcamera:?size=big"); }) ==
        "libcamera:?size=big: unknown option 'size' (known: buffers, fps, height, width)");
  // A real GPIO chip that isn't there: the trigger takes its line at once.
  const std::string gpio = message([] { make_trigger("gpio:facebooth-no-chip:3"); });
  CHECK(gpio.rfind("gpio:facebooth-no-chip:3: no such GPIO chip", 0) == 0);
}

TEST_CASE("libcamera without a camera: start() says which cameras exist, next() says not started") {
  LibcameraCamera first({});
  CHECK(first.description() == "libcamera:(first)");
  CHECK(first.next(std::chrono::milliseconds(10)).message == "libcamera:(first): not started");
  LibcameraCameraOptions o;
  o.id = "imx219";
  LibcameraCamera named(o);
  std::string a = "started", b = "started";
  try {
    first.start();
  } catch (const Error& e) {
    a = e.what();
  }
  try {
    named.start();
  } catch (const Error& e) {
    b = e.what();
  }
  // This machine has no camera; a machine with one would list it here.
  CHECK(a == "libcamera:(first): no such camera (cameras found: none)");
  CHECK(b == "libcamera:imx219: no such camera (cameras found: none)");
  CHECK(first.format().width == 0);
  first.stop();  // after a failed start: fine
  CHECK(make_camera("libcamera:?width=320&height=240")->description() == "libcamera:(first)");
}
