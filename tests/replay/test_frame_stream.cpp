// replay's frame streams (frame_stream.h): a cursor gives exactly the
// frames a plain decode gives, seeks back by reopening, and says when a file is
// shorter than its track; the prefetcher hands the pairs over in order from its
// own thread; clip_timing() without decoded frames gives the decoded times.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <thread>

#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/frame_stream.h"
#include "pipeline/replay/replay.h"

using namespace facebooth;
namespace fs = std::filesystem;

namespace {

constexpr int kFrames = 20;

// kFrames frames of 64×48, frame k a gradient shifted by k (each one distinct).
const std::string& clip() {
  static const std::string path = [] {
    const fs::path d = fs::temp_directory_path() / ("facebooth-test-frame-stream-" + std::to_string(::getpid()));
    fs::create_directories(d);
    const std::string p = (d / "clip.mp4").string();
    VideoWriter w(p, 64, 48, {});
    for (int k = 0; k < kFrames; ++k) {
      cv::Mat m(48, 64, CV_8UC3);
      for (int y = 0; y < m.rows; ++y)
        for (int x = 0; x < m.cols; ++x)
          m.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uchar>(3 * x + 8 * k), static_cast<uchar>(4 * y),
                                            static_cast<uchar>(10 * k));
      w.write(m);
    }
    w.finish();
    return p;
  }();
  return path;
}

std::vector<Frame> decoded() {
  std::vector<Frame> out;
  VideoReader r(clip());
  Frame f;
  while (r.read(f)) out.push_back(f);
  return out;
}

double diff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

}  // namespace

TEST_CASE("FrameCursor: the decoded frames, forwards, backwards (reopened) and past the end") {
  const std::vector<Frame> all = decoded();
  REQUIRE(all.size() == static_cast<size_t>(kFrames));
  FrameCursor c(clip(), kFrames);
  for (const size_t k : {0, 0, 3, 4, 11, 2, 2, 19, 5}) {
    INFO("frame " << k);
    CHECK(diff(c.at(k), all[k].image) == 0);
  }
  // A frame kept by the caller keeps its pixels when the cursor moves on.
  const cv::Mat kept = c.at(6);
  (void)c.at(7);
  CHECK(diff(kept, all[6].image) == 0);
  FrameCursor longer(clip(), kFrames + 5);
  CHECK_THROWS_WITH(longer.at(kFrames), Catch::Contains("has 20 frames but its track has 25"));
}

TEST_CASE("VideoReader::skip gives read()'s timestamps without the pixels") {
  const std::vector<Frame> all = decoded();
  VideoReader r(clip());
  Frame f;
  int64_t pts = -1;
  for (int k = 0; k < kFrames; ++k) {
    if (k % 3 == 1) {
      REQUIRE(r.read(f));
      CHECK(f.pts_us == all[static_cast<size_t>(k)].pts_us);
      CHECK(diff(f.image, all[static_cast<size_t>(k)].image) == 0);
    } else {
      REQUIRE(r.skip(pts));
      CHECK(pts == all[static_cast<size_t>(k)].pts_us);
    }
  }
  CHECK_FALSE(r.skip(pts));
}

TEST_CASE("PairPrefetcher: the pairs in order, the source only where wanted, errors passed on") {
  const std::vector<Frame> all = decoded();
  FrameCursor s(clip(), kFrames), t(clip(), kFrames);
  std::vector<std::pair<int, int>> pairs;
  std::vector<uint8_t> want;
  for (int k = 0; k < kFrames; ++k) {
    pairs.emplace_back(k / 2, k);  // a retime map: non-decreasing, frames repeated
    want.push_back(k % 4 != 3);
  }
  {
    PairPrefetcher p(s, t, pairs, want, 3);
    for (size_t k = 0; k < pairs.size(); ++k) {
      FramePair f;
      REQUIRE(p.next(f));
      INFO("pair " << k);
      CHECK(f.k == k);
      CHECK(diff(f.target, all[k].image) == 0);
      if (want[k]) {
        CHECK(diff(f.source, all[k / 2].image) == 0);
      } else {
        CHECK(f.source.empty());
      }
    }
    FramePair none;
    CHECK_FALSE(p.next(none));
  }
  {  // left after one pair: the thread stops and is joined
    PairPrefetcher p(s, t, pairs, want, 2);
    FramePair f;
    REQUIRE(p.next(f));
    CHECK(f.k == 0);
  }
  {  // a pair past the file's end: the decoding thread's Error, from next()
    FrameCursor longer(clip(), kFrames + 5);
    PairPrefetcher p(s, longer, {{0, 0}, {1, kFrames + 1}}, {1, 1});
    FramePair f;
    REQUIRE(p.next(f));
    CHECK(f.k == 0);
    CHECK_THROWS_WITH(p.next(f), Catch::Contains("has 20 frames but its track has 25"));
  }
  {  // two threads taking pairs: each pair once, every one
    PairPrefetcher p(s, t, pairs, want, 4);
    std::vector<int> got(pairs.size(), 0);
    std::vector<size_t> a, b;
    std::thread other([&] {
      FramePair f;
      while (p.next(f)) a.push_back(f.k);
    });
    FramePair f;
    while (p.next(f)) b.push_back(f.k);
    other.join();
    for (size_t k : a) ++got[k];
    for (size_t k : b) ++got[k];
    CHECK(a.size() + b.size() == pairs.size());
    CHECK(std::all_of(got.begin(), got.end(), [](int n) { return n == 1; }));
  }
}

TEST_CASE("clip_timing without decoded frames: the decoded frames' times") {
  TrackedClip loaded;
  loaded.video = clip();
  loaded.load_frames();
  const ClipTiming want = clip_timing(loaded);
  REQUIRE(want.pts_us.size() == static_cast<size_t>(kFrames));
  // No frames, no track: one pass over the stream without pixels.
  TrackedClip bare;
  bare.video = clip();
  const ClipTiming a = clip_timing(bare);
  CHECK(a.pts_us == want.pts_us);
  CHECK(a.times_s == want.times_s);
  CHECK(a.end_us == want.end_us);
  CHECK(a.duration_s == want.duration_s);
  CHECK(a.fps == want.fps);
  // A track with its (decoded) times: taken from it, the same.
  TrackedClip tracked;
  tracked.video = clip();
  tracked.track.frames.resize(kFrames);
  tracked.track.pts_us = want.pts_us;
  const ClipTiming b = clip_timing(tracked);
  CHECK(b.pts_us == want.pts_us);
  CHECK(b.times_s == want.times_s);
  CHECK(b.end_us == want.end_us);
  // A track of another length than the file: said, naming the file.
  TrackedClip wrong;
  wrong.video = clip();
  wrong.track.frames.resize(kFrames + 2);
  CHECK_THROWS_WITH(clip_timing(wrong), Catch::Contains("has 20 frames but its track has 22"));
}
