// replay()'s stages on their own: the kept alignment's round trip, the two
// threads' error paths, the retime's frame pairs, the debug frame choice.
#include <catch2/catch.hpp>

#include <atomic>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "pipeline/replay/stages.h"
#include "pipeline/replay/two_threads.h"

using namespace facebooth;

TEST_CASE("a kept alignment restores the drawn pixels exactly, in fewer bytes than the box") {
  AlignedFrame a;
  a.image = cv::Mat::zeros(120, 160, CV_8UC3);
  a.coverage = cv::Mat::zeros(120, 160, CV_8U);
  // An ellipse drawn, with a hole in it: two runs on the rows through the hole.
  cv::RNG rng(7);
  cv::Mat noise(120, 160, CV_8UC3);
  rng.fill(noise, cv::RNG::UNIFORM, 1, 255);
  cv::ellipse(a.coverage, {80, 60}, {50, 35}, 20, 0, 360, cv::Scalar(255), cv::FILLED);
  cv::circle(a.coverage, {80, 60}, 10, cv::Scalar(0), cv::FILLED);
  noise.copyTo(a.image, a.coverage);
  a.box = cv::Rect(20, 15, 125, 95);  // larger than what was drawn, as align_frame may give
  a.target_xy = Eigen::Matrix2Xf::Random(2, 5);
  a.visible = {1, 0, 1, 1, 0};

  const KeptAligned k = keep_aligned(a);
  REQUIRE_FALSE(k.empty());
  CHECK(k.box == cv::boundingRect(a.coverage));
  CHECK(k.pixels.size() == static_cast<size_t>(cv::countNonZero(a.coverage)));
  CHECK(k.bytes() < static_cast<size_t>(k.box.area()) * 4);  // image + coverage of the box
  const AlignedFrame r = restore_aligned(k, cv::Rect(0, 0, a.image.cols, a.image.rows), a.target_xy, a.visible);
  CHECK(cv::norm(r.image, a.image, cv::NORM_INF) == 0);
  CHECK(cv::norm(r.coverage, a.coverage, cv::NORM_INF) == 0);
  CHECK(r.box == k.box);
  CHECK(r.target_xy == a.target_xy);
  CHECK(r.visible == a.visible);

  AlignedFrame nothing = a;
  nothing.coverage.setTo(0);
  CHECK(keep_aligned(nothing).empty());
  CHECK(keep_aligned(nothing).bytes() == 0);
}

TEST_CASE("restore_aligned into a window is crop_aligned of the whole frame, and a kept box outside it is refused") {
  AlignedFrame a;
  a.image = cv::Mat::zeros(120, 160, CV_8UC3);
  a.coverage = cv::Mat::zeros(120, 160, CV_8U);
  cv::Mat noise(120, 160, CV_8UC3);
  cv::randu(noise, 0, 256);
  cv::ellipse(a.coverage, {80, 60}, {50, 35}, 20, 0, 360, cv::Scalar(255), cv::FILLED);
  noise.copyTo(a.image, a.coverage);
  a.box = cv::Rect(20, 15, 125, 95);
  a.target_xy = Eigen::Matrix2Xf::Random(2, 5) * 100.0f;
  a.visible = {1, 0, 1, 1, 0};
  const KeptAligned k = keep_aligned(a);
  CHECK(drawn_box(a) == k.box);

  const cv::Rect window(17, 9, 131, 104);
  const AlignedFrame r = restore_aligned(k, window, a.target_xy, a.visible);
  const AlignedFrame c = crop_aligned(a, window);
  REQUIRE(r.image.size() == window.size());
  REQUIRE(c.image.size() == window.size());
  CHECK(cv::norm(r.image, c.image, cv::NORM_INF) == 0);
  CHECK(cv::norm(r.coverage, c.coverage, cv::NORM_INF) == 0);
  CHECK(cv::norm(r.image, a.image(window), cv::NORM_INF) == 0);
  CHECK(r.box == k.box - window.tl());
  CHECK(c.box == (a.box & window) - window.tl());
  CHECK(r.target_xy == c.target_xy);
  CHECK(r.target_xy(0, 2) == a.target_xy(0, 2) - 17.0f);
  CHECK(r.target_xy(1, 4) == a.target_xy(1, 4) - 9.0f);

  CHECK_THROWS_WITH(restore_aligned(k, cv::Rect(40, 9, 100, 104), a.target_xy, a.visible),
                    Catch::Contains("outside its composite window"));
}

TEST_CASE("on_two_threads: both run, and an error on either side comes back after the helper is joined") {
  std::atomic<int> ran{0};
  on_two_threads([&] { ++ran; }, [&] { ++ran; }, [] {});
  CHECK(ran == 2);

  // The helper's error, once main is done.
  bool main_done = false;
  CHECK_THROWS_WITH(on_two_threads([] { throw std::runtime_error("helper"); }, [&] { main_done = true; }, [] {}),
                    "helper");
  CHECK(main_done);

  // Main's error: stop() is called and the helper, told so, ends and is joined.
  std::atomic<bool> stop{false};
  std::atomic<bool> helper_ended{false};
  CHECK_THROWS_WITH(on_two_threads(
                        [&] {
                          while (!stop) std::this_thread::yield();
                          helper_ended = true;
                        },
                        [] { throw std::runtime_error("main"); }, [&] { stop = true; }),
                    "main");
  CHECK(helper_ended);
}

TEST_CASE("RetimedPairs: pairs in output order, the output's clock the driving clip's") {
  RetimedPairs p;
  p.pairs = {{0, 0}, {0, 1}, {2, 2}};
  p.source_time.fps = 25;
  p.target_time.fps = 30;
  p.direction = RetimeDirection::SourceToTarget;
  CHECK(p.output_time().fps == 30);
  p.direction = RetimeDirection::TargetToSource;
  CHECK(p.output_time().fps == 25);
  const auto fp = p.frame_pairs();
  REQUIRE(fp.size() == 3);
  CHECK(fp[1] == std::pair<int, int>(0, 1));
  CHECK(fp[2] == std::pair<int, int>(2, 2));
}

TEST_CASE("ReplayDebug: six evenly spaced frames by default, the frames asked for otherwise, none without a folder") {
  const ReplayDebug none("", {}, 60);
  CHECK_FALSE(none.drawn(0));
  const std::string dir = (std::filesystem::temp_directory_path() / "facebooth-test-stages-debug").string();
  const ReplayDebug every(dir, {}, 60);
  int drawn = 0;
  for (size_t k = 0; k < 60; ++k) drawn += every.drawn(k);
  CHECK(drawn == 6);
  CHECK(every.drawn(0));
  CHECK(every.drawn(50));
  CHECK_FALSE(every.drawn(51));
  const ReplayDebug asked(dir, {3, 44}, 60);
  CHECK(asked.drawn(3));
  CHECK(asked.drawn(44));
  CHECK_FALSE(asked.drawn(0));
  const ReplayDebug short_clip(dir, {}, 4);  // fewer than six frames: every one
  for (size_t k = 0; k < 4; ++k) CHECK(short_clip.drawn(k));
  std::filesystem::remove_all(dir);
}
