// Real footage (../shared/media; registered only when it exists): the same
// woman 5 s apart is one person, three different people are not.
#include <catch2/catch.hpp>

#include <cstdio>

#include "pipeline/media/media.h"
#include "tests/identity/identity_test_util.h"

using namespace facebooth;

namespace {

cv::Mat frame_of(const std::string& clip, int index) {
  const std::string path = std::string(FACEBOOTH_SHARED_DIR) + "/media/" + clip;
  VideoReader r(path);
  Frame f;
  for (int i = 0; i <= index; ++i)
    if (!r.read(f)) FAIL(path << " has fewer than " << index + 1 << " frames");
  return f.image;
}

struct Shot {
  const char* clip;
  int frame;
};

}  // namespace

TEST_CASE("shared clips: same person < 0.6, different people > 0.6, batch = single", "[identity][shared]") {
  const auto& net = fbtest::descriptor_net();
  const Shot shots[] = {{"clip_lp_d10_woman_selfie_talking.mp4", 0},
                        {"clip_lp_d10_woman_selfie_talking.mp4", 150},
                        {"clip_vr_4_woman_bluebg_talking.mp4", 0},
                        {"clip_lp_d18_man_greybg_expressions.mp4", 0}};
  std::vector<cv::Mat> imgs;
  std::vector<std::array<cv::Point2f, 68>> lms;
  std::vector<FaceDescriptor> single;
  for (const Shot& s : shots) {
    imgs.push_back(frame_of(s.clip, s.frame));
    lms.push_back(fbtest::landmarks_of(imgs.back(), std::string(s.clip) + " frame " + std::to_string(s.frame)));
    single.push_back(net.describe(imgs.back(), lms.back()));
  }
  const float same = descriptor_distance(single[0], single[1]);
  const float vs_vr4 = descriptor_distance(single[0], single[2]);
  const float vs_d18 = descriptor_distance(single[0], single[3]);
  const float d10b_vr4 = descriptor_distance(single[1], single[2]);
  const float d10b_d18 = descriptor_distance(single[1], single[3]);
  const float vr4_d18 = descriptor_distance(single[2], single[3]);
  std::printf("d10 frame 0 vs d10 frame 150: %.3f\n", same);
  std::printf("d10 frame 0 vs vr_4: %.3f, vs d18: %.3f; d10 frame 150 vs vr_4: %.3f, vs d18: %.3f; vr_4 vs d18: %.3f\n",
              vs_vr4, vs_d18, d10b_vr4, d10b_d18, vr4_d18);
  CHECK(same < 0.6f);
  CHECK(vs_vr4 > 0.6f);
  CHECK(vs_d18 > 0.6f);
  CHECK(d10b_vr4 > 0.6f);
  CHECK(d10b_d18 > 0.6f);
  CHECK(vr4_d18 > 0.6f);

  const auto batch = net.describe(imgs, lms);
  REQUIRE(batch.size() == single.size());
  double worst = 0;
  for (size_t i = 0; i < single.size(); ++i) worst = std::max(worst, fbtest::max_abs_diff(batch[i], single[i]));
  std::printf("shared clips, batched vs single: max |diff| %.2e\n", worst);
  CHECK(worst < 1e-6);
}
