// The kiosk's live composite preview (firmware-app/daemon/composite_preview.h)
// on the fixture pair (one face, two head motions), and its kiosk routes.
#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/camera.h"
#include "capture/trigger.h"
#include "firmware-app/daemon/composite_preview.h"
#include "firmware-app/daemon/config.h"
#include "firmware-app/daemon/kiosk.h"
#include "firmware-app/daemon/status_server.h"
#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"
#include "pipeline/track/track.h"
#include "tests/daemon/daemon_test_util.h"
// After the headers above (Eigen): included before them, Eigen's product headers fail to compile.
#include <httplib.h>

using namespace facebooth;
using namespace facebooth::daemon;
using namespace std::chrono_literals;

namespace {

std::vector<cv::Mat> decode(const std::string& video) {
  std::vector<cv::Mat> out;
  VideoReader r(video);
  Frame f;
  while (r.read(f)) out.push_back(f.image);
  return out;
}

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}

class QuietTrigger final : public Trigger {
 public:
  std::optional<TriggerEvent> wait(std::chrono::microseconds timeout) override {
    std::this_thread::sleep_for(std::min(timeout, std::chrono::microseconds(20000)));
    return std::nullopt;
  }
  void stop() override {}
  std::string description() const override { return "quiet"; }
};

}  // namespace

TEST_CASE("composite preview: the source face in the target frame, the target elsewhere, index modulo the target", "[daemon][kiosk]") {
  const test::FixtureClips& clips = test::fixture_clips(320, 320, 90);
  const std::vector<cv::Mat> source = decode(clips.source);
  const Track target_track = Track::load((std::filesystem::path(clips.prepared) / "target.json").string(), &model());
  const std::vector<cv::Mat> target =
      decode(prepared_clip_path(clips.prepared, target_track.video));
  REQUIRE(source.size() >= 40);
  REQUIRE(target.size() == target_track.frames.size());

  // The source tracked on the fly, as the recorder's tracker does.
  OnlineTracker tracker(model(), LandmarkDetector(FACEBOOTH_DLIB_LANDMARKS));
  FaceState state;
  for (size_t i = 0; i <= 30; ++i) {
    Frame f;
    f.image = source[i];
    f.index = static_cast<int64_t>(i);
    f.pts_us = static_cast<int64_t>(i) * 33'333;
    state = tracker.push(f);
  }
  REQUIRE(state.tracked);
  REQUIRE(target_track.frames[30].tracked);

  CompositePreview preview(model());
  CHECK_THROWS_AS(preview.compose(source[30], state, tracker.identity(), 30), Error);  // no target yet
  CHECK_THROWS_AS(preview.set_target(test::fresh_dir("not-prepared")), Error);
  preview.set_target(clips.prepared);
  CHECK(preview.target() == clips.prepared);
  CHECK(preview.target_frames() == static_cast<int>(target.size()));
  CompositeTiming timing;

  // No face in the source frame: target frame index mod length, unchanged.
  FaceState lost = state;
  lost.tracked = false;
  const int64_t n = static_cast<int64_t>(target.size());
  const cv::Mat passed = preview.compose(source[30], lost, tracker.identity(), n + 5, &timing);
  REQUIRE(passed.size() == target[5].size());
  CHECK(cv::norm(passed, target[5], cv::NORM_INF) == 0);
  CHECK(timing.passed_through == 1);
  CHECK(timing.composited == 0);

  // A face: composited into target frame 30 — changed inside the face, the
  // target bit for bit away from it, and (one face in both clips) close to
  // the target inside it.
  const cv::Mat out = preview.compose(source[30], state, tracker.identity(), 30, &timing);
  CHECK(timing.composited == 1);
  REQUIRE(out.size() == target[30].size());
  REQUIRE(out.type() == CV_8UC3);
  const cv::Rect2f box = box_from_landmarks(target_track.frames[30].landmarks);
  const cv::Rect face_box = cv::Rect(box) & cv::Rect(0, 0, out.cols, out.rows);
  cv::Rect around(static_cast<int>(box.x - 0.4f * box.width), static_cast<int>(box.y - 0.5f * box.height),
                  static_cast<int>(1.8f * box.width), static_cast<int>(2.0f * box.height));
  around &= cv::Rect(0, 0, out.cols, out.rows);
  cv::Mat outside(out.size(), CV_8U, cv::Scalar(255));
  outside(around).setTo(0);
  cv::Mat diff;
  cv::absdiff(out, target[30], diff);
  cv::Mat grey;
  cv::cvtColor(diff, grey, cv::COLOR_BGR2GRAY);
  double outside_max = 0;
  cv::minMaxLoc(grey, nullptr, &outside_max, nullptr, nullptr, outside);
  CHECK(outside_max == 0);
  const int changed = cv::countNonZero(grey(face_box) > 0);
  CHECK(changed > face_box.area() / 4);
  const cv::Scalar mean_inside = cv::mean(diff(face_box));
  if (const char* dbg = std::getenv("FACEBOOTH_TEST_DEBUG_DIR")) {
    cv::imwrite(std::string(dbg) + "/composite.png", out);
    cv::imwrite(std::string(dbg) + "/target.png", target[30]);
    cv::imwrite(std::string(dbg) + "/source.png", source[30]);
  }
  INFO("mean |composite - target| in the face box: " << mean_inside[0] << ", " << mean_inside[1] << ", " << mean_inside[2]);
  // The source's expression differs (its mouth opens): |diff| ≈ 14 measured; a
  // seam on the rendered face's edge (sampling black there) brightened the
  // whole face by ~+30 levels (mean |diff| 32).
  CHECK((mean_inside[0] + mean_inside[1] + mean_inside[2]) / 3 < 20);
  // No overall brightness or tint: the signed mean over the changed pixels is
  // within 8 levels in every channel (measured B 4.2, G 1.5, R −0.4).
  cv::Mat signed_diff;
  cv::subtract(out, target[30], signed_diff, cv::noArray(), CV_16SC3);
  const cv::Scalar bias = cv::mean(signed_diff, grey > 0);
  INFO("signed mean (composite - target) where changed: " << bias[0] << ", " << bias[1] << ", " << bias[2]);
  for (int c = 0; c < 3; ++c) CHECK(std::abs(bias[c]) < 8);
  CHECK(timing.align_ms > 0);
  CHECK(timing.blend_ms > 0);
}

TEST_CASE("composite preview: the face parse with a model per visitor and nothing of the source's foreign parts composited", "[daemon][kiosk]") {
  const test::FixtureClips& clips = test::fixture_clips(320, 320, 90);
  const std::vector<cv::Mat> source = decode(clips.source);
  const Track target_track = Track::load((std::filesystem::path(clips.prepared) / "target.json").string(), &model());
  const std::vector<cv::Mat> target = decode(prepared_clip_path(clips.prepared, target_track.video));
  OnlineTracker tracker(model(), LandmarkDetector(FACEBOOTH_DLIB_LANDMARKS));
  CompositePreview on(model()), off(model(), "face", false);
  on.set_target(clips.prepared);
  off.set_target(clips.prepared);
  // Each kept frame's front parts, cropped: at most a byte a pixel of the
  // kept frames (a third of the frames' own bytes), once, in set_target.
  CHECK(on.target_parse_bytes() > 0);
  CHECK(on.target_parse_bytes() <= static_cast<size_t>(on.target_frames()) * (320 * 320 + 64));
  CHECK(off.target_parse_bytes() == 0);

  int tracked = 0, first_model = -1, after_forget = -1;
  CompositeTiming timing;
  for (size_t i = 0; i < 40; ++i) {
    Frame f;
    f.image = source[i];
    f.index = static_cast<int64_t>(i);
    f.pts_us = static_cast<int64_t>(i) * 33'333;
    const FaceState s = tracker.push(f);
    if (!s.tracked) continue;
    ++tracked;
    if (i == 25) on.forget_visitor();  // a new visitor: the model is made again from the next frames
    CompositeFaults fa, fb;
    const cv::Mat a = on.compose(source[i], s, tracker.identity(), f.index, &timing, &fa);
    const cv::Mat b = off.compose(source[i], s, tracker.identity(), f.index, nullptr, &fb);
    const cv::Mat& t = target[i % target.size()];
    REQUIRE(a.size() == t.size());
    REQUIRE(fa.region.size() == t.size());
    // Outside the composite's region both are the target bit for bit.
    cv::Mat diff, grey;
    cv::absdiff(a, t, diff);
    cv::cvtColor(diff, grey, cv::COLOR_BGR2GRAY);
    CHECK(cv::countNonZero(grey & (fa.region == 0)) == 0);
    CHECK(cv::countNonZero(fa.region) > 0);
    if (fa.visitor_model) {
      if (first_model < 0) first_model = tracked;
      if (i > 25 && after_forget < 0) after_forget = tracked;
      CHECK(fa.source_foreign == 0);  // what the source's parse calls foreign never enters the region
      CHECK(fb.source_foreign >= 0);  // measured with the parse off too
    } else {
      CHECK(fa.source_foreign == -1);
    }
  }
  INFO("visitor model from tracked composite " << first_model << ", after forget_visitor from " << after_forget);
  // 5 seeds, every 2nd tracked composite: the model from the 9th on.
  CHECK(first_model == 9);
  CHECK(after_forget > 0);
  CHECK(timing.parse_ms > 0);
}

TEST_CASE("kiosk composite routes: 503 without a model, and with one frames while watched", "[daemon][kiosk]") {
  const test::FixtureClips& clips = test::fixture_clips(320, 320, 90);
  Config cfg;
  cfg.targets = {clips.prepared};
  cfg.active_target = clips.prepared;
  cfg.output_dir = test::fresh_dir("kiosk-composite-output");
  cfg.state_dir = test::fresh_dir("kiosk-composite-state");
  auto camera = make_camera("file:" + clips.source + "?pace=real&loop=1");
  KioskTrigger trigger(std::make_unique<QuietTrigger>());
  LandmarkDetector detector(FACEBOOTH_DLIB_LANDMARKS);
  const auto status = [] { return std::string("{\"state\":\"idle\"}"); };
  StatusEndpoint tcp;
  tcp.kind = StatusEndpoint::Kind::Tcp;
  tcp.port = 0;
  {
    Kiosk bare(cfg, *camera, trigger, detector, status, [] { return std::string(); });
    StatusServer server(tcp, status, &bare);
    httplib::Client c("127.0.0.1", server.port());
    auto r = c.Get("/kiosk/composite.mjpg");
    REQUIRE(r);
    CHECK(r->status == 503);
    r = c.Get("/kiosk/composite.jpg");
    REQUIRE(r);
    CHECK(r->status == 503);
    r = c.Get("/kiosk/state");
    REQUIRE(r);
    CHECK(nlohmann::json::parse(r->body)["preview"]["composite"]["available"] == false);
  }
  Kiosk kiosk(cfg, *camera, trigger, detector, status, [] { return std::string(); }, &model());
  StatusServer server(tcp, status, &kiosk);
  httplib::Client c("127.0.0.1", server.port());
  // Asking for it is watching it: the idle tracker feeds the composite thread.
  std::string jpeg;
  const auto end = std::chrono::steady_clock::now() + 60s;
  while (std::chrono::steady_clock::now() < end) {
    auto r = c.Get("/kiosk/composite.jpg");
    REQUIRE(r);
    if (r->status == 200) {
      auto s = c.Get("/kiosk/state");
      REQUIRE(s);
      if (nlohmann::json::parse(s->body)["preview"]["composite"]["composited"].get<int64_t>() >= 3) {
        jpeg = r->body;
        break;
      }
    }
    std::this_thread::sleep_for(100ms);
  }
  REQUIRE_FALSE(jpeg.empty());
  const cv::Mat img = cv::imdecode(std::vector<uchar>(jpeg.begin(), jpeg.end()), cv::IMREAD_COLOR);
  CHECK(img.cols == 320);
  CHECK(img.rows == 320);
  auto s = c.Get("/kiosk/state");
  REQUIRE(s);
  const auto st = nlohmann::json::parse(s->body);
  const auto& comp = st["preview"]["composite"];
  CHECK(comp["target"] == clips.prepared);
  CHECK(comp["error"] == "");
  CHECK(comp["ms"]["align"].get<double>() > 0);
  CHECK(st["preview"]["hint"] == "ok");  // the hint from the idle tracker's face
  // Frames keep coming: the composite follows the camera (the window grows
  // with test::time_scale() for the sanitized builds; the count does not).
  const int64_t f0 = comp["frames"];
  std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int64_t>(1000 * facebooth::test::time_scale())));
  s = c.Get("/kiosk/state");
  REQUIRE(s);
  CHECK(nlohmann::json::parse(s->body)["preview"]["composite"]["frames"].get<int64_t>() >= f0 + 5);
}
