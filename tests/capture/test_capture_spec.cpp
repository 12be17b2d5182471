// Config strings: the fake camera's spec, make_camera, make_trigger.
#include <catch2/catch.hpp>

#include <fstream>

#include "capture/fake_camera.h"
#include "capture/fake_trigger.h"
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
  CHECK_THROWS_MATCHES(make_camera("v4l2:/dev/video0"), Error,
                       Catch::Message("v4l2:/dev/video0: unknown camera kind (known: file:)"));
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
  CHECK_THROWS_MATCHES(make_trigger("gpio:gpiochip0:17"), Error,
                       Catch::Message("gpio:gpiochip0:17: unknown trigger kind (known: script:)"));
}
