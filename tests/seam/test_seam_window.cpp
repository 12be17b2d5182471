// The sliding-window seam (SlidingSeam): the whole-clip cut on a clip that
// fits its window, fixed labels that never change, and how close a sliding
// cut comes to the whole-clip one on the generated face sequence.
#include <catch2/catch.hpp>

#include "pipeline/common/error.h"
#include "pipeline/seam/seam.h"
#include "seam_test_util.h"

using namespace facebooth;
using namespace facebooth::test;

namespace {

// Frame t of a whole problem pushed into the sliding seam.
bool push_frame(SlidingSeam& s, const SeamProblem& p, size_t t) {
  return s.push(p.source[t], p.target[t], p.active[t], p.source_hard.empty() ? std::vector<int32_t>{} : p.source_hard[t]);
}

// The problem's per-frame core (face_problem gives one list for every frame).
SeamProblem per_frame_core(SeamProblem p) {
  if (p.source_hard.size() == 1) p.source_hard.assign(p.source.size(), p.source_hard.front());
  return p;
}

}  // namespace

TEST_CASE("sliding seam: a clip no longer than the window gets the whole-clip labels") {
  const SeamProblem p = per_frame_core(face_problem(face_scene(), 24, true, 11));
  const SeamLabels whole = solve_seam(p);
  SlidingSeam s(p, 24, 8);
  for (size_t t = 0; t < p.source.size(); ++t) CHECK_FALSE(push_frame(s, p, t));
  s.finish();
  REQUIRE(s.cuts() == 1);
  REQUIRE(s.fixed() == p.source.size());
  CHECK(s.lambda() == whole.lambda);
  REQUIRE(s.held_from() == 0);
  for (size_t t = 0; t < p.source.size(); ++t) CHECK(s.labels(t) == whole.source[t]);
}

TEST_CASE("sliding seam: fixed labels never change, hard labels hold, and the cut follows the whole-clip one") {
  const int frames = 90;
  const SeamProblem p = per_frame_core(face_problem(face_scene(), frames, true, 5));
  const SeamLabels whole = solve_seam(p);
  for (const auto& [window, step] : {std::pair{10, 5}, std::pair{20, 5}, std::pair{30, 10}}) {
    SlidingSeam s(p, window, step);
    std::vector<std::vector<uint8_t>> got(frames);  // each frame's labels when it was fixed
    size_t seen = 0;
    auto take_fixed = [&] {
      // The last fixed frame is held: its labels must still be the ones it was fixed with.
      if (seen > 0) REQUIRE(s.labels(seen - 1) == got[seen - 1]);
      for (; seen < s.fixed(); ++seen) got[seen] = s.labels(seen);
    };
    for (size_t t = 0; t < static_cast<size_t>(frames); ++t) {
      const bool cut = push_frame(s, p, t);
      CHECK(s.pushed() - s.fixed() <= static_cast<size_t>(window));  // the window is bounded
      if (cut) take_fixed();
    }
    s.finish();
    take_fixed();
    REQUIRE(s.fixed() == static_cast<size_t>(frames));
    size_t agree = 0, total = 0;
    for (size_t t = 0; t < got.size(); ++t) {
      REQUIRE(got[t].size() == static_cast<size_t>(p.vertex_count));
      for (int32_t v : p.target_hard) CHECK(got[t][static_cast<size_t>(v)] == 0);
      for (int32_t v : p.source_hard[t])
        if (p.active[t][static_cast<size_t>(v)]) CHECK(got[t][static_cast<size_t>(v)] == 1);
      for (size_t v = 0; v < got[t].size(); ++v) {
        if (!p.active[t][v]) continue;
        ++total;
        agree += got[t][v] == whole.source[t][v];
      }
    }
    SeamLabels sliding;
    sliding.source = got;
    const double change = label_change_rate(p, sliding), whole_change = label_change_rate(p, whole);
    const double diff = seam_colour_difference(p, sliding), whole_diff = seam_colour_difference(p, whole);
    WARN("window " << window << ", step " << step << ": " << 100.0 * static_cast<double>(agree) / static_cast<double>(total)
                   << " % of active vertex-frames as the whole-clip cut; label change rate " << change << " (whole "
                   << whole_change << "), seam colour difference " << diff << " (whole " << whole_diff << "), "
                   << s.cuts() << " cuts");
    CHECK(static_cast<double>(agree) >= 0.97 * static_cast<double>(total));
    CHECK(diff <= 1.05 * whole_diff);
    CHECK(change <= whole_change + 0.01);
  }
}

TEST_CASE("sliding seam without temporal edges fixes every frame as it comes: the per-frame cut") {
  SeamProblem p = per_frame_core(face_problem(face_scene(), 6, true, 3));
  p.temporal = false;
  const SeamLabels whole = solve_seam(p);
  SlidingSeam s(p, 20, 5);
  for (size_t t = 0; t < p.source.size(); ++t) {
    CHECK(push_frame(s, p, t));
    CHECK(s.fixed() == t + 1);
    CHECK(s.labels(t) == whole.source[t]);
  }
  CHECK_THROWS_AS(SlidingSeam(p, 4, 5), Error);
  CHECK_THROWS_AS(SlidingSeam(p, 4, 0), Error);
}

TEST_CASE("a fixed first frame is honoured and pulls the next frame through the temporal edges") {
  SeamProblem p = per_frame_core(face_problem(face_scene(), 2, false, 9));
  const SeamLabels free_cut = solve_seam(p);
  // Frame 0 fixed to all source where active (outside the target's hard loop).
  std::vector<uint8_t> all(static_cast<size_t>(p.vertex_count), 0);
  for (size_t v = 0; v < all.size(); ++v) all[v] = p.active[0][v];
  for (int32_t v : p.target_hard) all[static_cast<size_t>(v)] = 0;
  p.first_frame_labels = all;
  const SeamLabels pulled = solve_seam(p);
  CHECK(pulled.source[0] == all);
  size_t before = 0, after = 0;
  for (size_t v = 0; v < all.size(); ++v) before += free_cut.source[1][v], after += pulled.source[1][v];
  WARN("frame 1's source vertices: " << before << " cut freely, " << after << " with frame 0 all source");
  CHECK(after >= before);
  p.first_frame_labels.resize(3);
  CHECK_THROWS_AS(solve_seam(p), Error);
}
