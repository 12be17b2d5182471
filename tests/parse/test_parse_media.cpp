// The face parse on named frames of the shared clips (registered only when
// ../shared exists), against regions marked by hand on the frames (pixel
// coordinates read off the frames at 3–4× zoom): lwbsza's grey fringe, d13's
// rims, d30's hand, clean foreheads and cheeks of vr_4 and d10 (d10's
// forehead from 18 px below the hairline: the hair label reaches ~8 px below
// it there). Each clip is
// tracked on the fly up to the named frame; its model is built from 8 frames
// spread over those, and the last 5 frames are parsed in order by one parser.
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/media/media.h"
#include "pipeline/parse/parse.h"
#include "pipeline/track/track.h"

using namespace facebooth;

namespace {

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}
std::string media(const std::string& name) { return std::string(FACEBOOTH_SHARED_DIR) + "/media/" + name; }

struct Parsed {
  cv::Mat image;
  FaceParse parse;
  ParseModel model;
};

// mesh_only: the landmarks taken from the mesh, as the composite parses an aligned source.
Parsed parse_clip(const std::string& clip, int frame, bool mesh_only = false) {
  VideoReader reader(media(clip));
  OnlineTracker tracker(model(), LandmarkDetector(FACEBOOTH_DLIB_LANDMARKS));
  std::vector<Frame> frames;
  for (int t = 0; t <= frame; ++t) {
    Frame f;
    REQUIRE(reader.read(f));
    tracker.push(f);
    frames.push_back(f);
  }
  const Track track = tracker.track();
  auto input = [&](size_t t) {
    FaceInput in;
    in.image = frames[t].image;
    in.xy = track.vertices_2d(model(), t);
    std::array<cv::Point2f, 68> lm{};
    for (size_t i = 0; i < 68; ++i) lm[i] = track.frames[t].landmarks.pt[i];
    if (!mesh_only) in.landmarks = lm;
    return in;
  };
  std::vector<FaceInput> seeds;
  for (int k = 0; k < 8; ++k) {
    const size_t t = static_cast<size_t>(k * frame / 8);
    if (track.frames[t].tracked) seeds.push_back(input(t));
  }
  REQUIRE(track.frames[static_cast<size_t>(frame)].tracked);
  Parsed p;
  p.model = build_parse_model(seeds, &model().topology());
  FaceParser parser(p.model, &model().topology());
  for (int t = std::max(0, frame - 4); t <= frame; ++t)
    if (track.frames[static_cast<size_t>(t)].tracked) p.parse = parser.parse(input(static_cast<size_t>(t)));
  p.image = frames[static_cast<size_t>(frame)].image;
  if (const char* dir = std::getenv("FACEBOOTH_PARSE_PNG_DIR"))  // for people: what the checks read
    write_parse_png(std::string(dir) + "/" + clip + "_" + std::to_string(frame) + ".png", p.image, p.parse);
  return p;
}

cv::Mat rects(cv::Size size, const std::vector<cv::Rect>& rs) {
  cv::Mat m = cv::Mat::zeros(size, CV_8U);
  for (const auto& r : rs) cv::rectangle(m, r, 255, cv::FILLED);
  return m;
}

// Share of the points along a polyline (every 2 px) with a glasses label within `radius` px.
double line_hit(const FaceParse& p, const std::vector<cv::Point>& line, int radius) {
  int n = 0, hit = 0;
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    const cv::Point2f a = line[i], b = line[i + 1];
    const int steps = std::max(1, cvRound(cv::norm(b - a) / 2));
    for (int k = 0; k < steps; ++k) {
      const cv::Point2f q = a + (b - a) * (static_cast<float>(k) / static_cast<float>(steps));
      ++n;
      bool found = false;
      for (int dy = -radius; dy <= radius && !found; ++dy)
        for (int dx = -radius; dx <= radius && !found; ++dx) {
          const int x = cvRound(q.x) + dx, y = cvRound(q.y) + dy;
          if (x >= 0 && y >= 0 && x < p.labels.cols && y < p.labels.rows &&
              p.labels.at<uint8_t>(y, x) == static_cast<uint8_t>(FacePart::Glasses))
            found = true;
        }
      hit += found;
    }
  }
  return n ? static_cast<double>(hit) / n : 0;
}

void print_parts(const char* what, const FaceParse& p, const cv::Mat& region) {
  std::printf("%s:", what);
  for (int i = 0; i < kFacePartCount; ++i) {
    const double f = part_fraction(p, region, {static_cast<FacePart>(i)});
    if (f > 0) std::printf(" %s %.3f", part_name(static_cast<FacePart>(i)), f);
  }
  std::printf("\n");
}

}  // namespace

TEST_CASE("lwbsza frame 37: the grey fringe across her forehead is hair, not skin") {
  const Parsed p = parse_clip("clip_grid_lwbsza_olderwoman_bluebg_talking_lowres.mpg", 37);
  REQUIRE(!p.model.hair.empty());
  // Left and right of the parting, down to the fringe's lower edge (the skin
  // seen through the parting, x 150–170, is left out).
  const cv::Mat fringe = rects(p.image.size(), {{132, 108, 17, 18}, {175, 108, 41, 21}});
  print_parts("lwbsza fringe", p.parse, fringe);
  CHECK(part_fraction(p.parse, fringe, {FacePart::Hair}) >= 0.85);
  CHECK(part_fraction(p.parse, fringe, {FacePart::Skin}) <= 0.1);
}

TEST_CASE("lwbsza frame 37: her fringe lies over both brows, and its tips there are hair, not brow") {
  const Parsed p = parse_clip("clip_grid_lwbsza_olderwoman_bluebg_talking_lowres.mpg", 37);
  std::printf("lwbsza hair just above the brows: %.2f %.2f\n", p.model.hair_above_brows[0], p.model.hair_above_brows[1]);
  CHECK(p.model.brows_under_hair[0]);
  CHECK(p.model.brows_under_hair[1]);
  CHECK(p.parse.brows_under_hair[0]);
  CHECK(p.parse.brows_under_hair[1]);
  // Both brows' boxes (the fringe's tips over them, her skin between).
  const cv::Mat brows = rects(p.image.size(), {{122, 136, 30, 14}, {178, 136, 34, 14}});
  print_parts("lwbsza brows", p.parse, brows);
  CHECK(part_fraction(p.parse, brows, {FacePart::Brows}) <= 0.02);
  CHECK(part_fraction(p.parse, brows, {FacePart::Hair}) >= 0.3);
}

TEST_CASE("d13 frame 175: the glasses' rims are glasses, most of each rim") {
  const Parsed p = parse_clip("clip_lp_d13_man_glasses_phone_talking.mp4", 175);
  REQUIRE(p.model.glasses);
  const std::vector<cv::Point> left_top = {{197, 503}, {227, 498}, {260, 495}, {310, 498}, {340, 503}, {352, 512}};
  const std::vector<cv::Point> bridge = {{352, 512}, {397, 512}};
  const std::vector<cv::Point> right_top = {{397, 507}, {413, 498}, {460, 494}, {510, 495}, {543, 503}, {550, 513}};
  const std::vector<cv::Point> left_lower = {{213, 567}, {243, 578}, {287, 580}, {320, 572}, {342, 557}};
  const std::vector<cv::Point> right_lower = {{413, 563}, {453, 578}, {493, 578}, {530, 570}, {548, 553}};
  const double top = (line_hit(p.parse, left_top, 4) + line_hit(p.parse, right_top, 4)) / 2;
  const double br = line_hit(p.parse, bridge, 4);
  const double lower = (line_hit(p.parse, left_lower, 4) + line_hit(p.parse, right_lower, 4)) / 2;
  std::printf("d13 rims labelled glasses: top %.3f, bridge %.3f, lower lens edges %.3f\n", top, br, lower);
  CHECK(top >= 0.85);
  CHECK(br >= 0.8);
  CHECK(lower >= 0.3);
  // Cheeks below the lenses: no glasses spill.
  const cv::Mat cheeks = rects(p.image.size(), {{230, 610, 60, 40}, {440, 610, 60, 40}});
  print_parts("d13 cheeks", p.parse, cheeks);
  CHECK(part_fraction(p.parse, cheeks, {FacePart::Glasses, FacePart::Occluder}) <= 0.02);
}

TEST_CASE("d30: the hand on her cheek is an occluder, the cheek beside it stays skin") {
  cv::Mat image = cv::imread(media("photo_lp_d30_woman_studio_hand_on_cheek.jpg"), cv::IMREAD_COLOR);
  REQUIRE(!image.empty());
  LandmarkDetector det(FACEBOOTH_DLIB_LANDMARKS);
  const auto boxes = det.detect_faces(image, 0);
  REQUIRE(!boxes.empty());
  const Landmarks68 lm = det.fit(image, boxes[0]);
  FaceInput in;
  in.image = image;
  in.landmarks = lm.pt;
  const ParseModel m = build_parse_model({in}, nullptr);
  const FaceParse p = parse_face(m, nullptr, in);
  // Fingers against the cheek, the palm under the jaw, the wrist under the chin.
  const cv::Mat hand = rects(image.size(), {{143, 300, 20, 38}, {147, 387, 41, 27}, {197, 427, 34, 37}});
  const cv::Mat cheek = rects(image.size(), {{172, 290, 16, 28}});
  print_parts("d30 hand", p, hand);
  print_parts("d30 cheek beside the hand", p, cheek);
  // Measured 0.774: the shaded side of the index finger, against her hair, reads as hair (0.159).
  CHECK(part_fraction(p, hand, {FacePart::Occluder}) >= 0.75);
  CHECK(part_fraction(p, cheek, {FacePart::Skin}) >= 0.9);
}

TEST_CASE("vr_4 frame 100 and d10 frame 150: clean foreheads and cheeks are skin") {
  struct Case {
    const char* clip;
    int frame;
    std::vector<cv::Rect> forehead, cheeks;
  };
  for (const Case& c : {Case{"clip_vr_4_woman_bluebg_talking.mp4", 100, {{330, 100, 100, 45}}, {{290, 205, 45, 40}, {420, 205, 40, 35}}},
                        Case{"clip_lp_d10_woman_selfie_talking.mp4", 150, {{200, 118, 100, 37}}, {{170, 265, 45, 45}, {305, 265, 40, 45}}}}) {
    const Parsed p = parse_clip(c.clip, c.frame);
    CHECK(!p.model.glasses);
    for (const auto& [what, rs] : {std::pair{"forehead", c.forehead}, std::pair{"cheeks", c.cheeks}}) {
      const cv::Mat region = rects(p.image.size(), rs);
      print_parts((std::string(c.clip) + " " + what).c_str(), p.parse, region);
      CHECK(part_fraction(p.parse, region, {FacePart::Skin}) >= 0.95);
      CHECK(part_fraction(p.parse, region, {FacePart::Hair, FacePart::Occluder, FacePart::FacialHair, FacePart::Glasses}) <= 0.03);
    }
  }
}

TEST_CASE("d10 frame 150: her raised brows are brows, the whole of them, not hair") {
  // Her brows sit 0.2–0.3 of an eye distance above where the mesh puts
  // them: with the mesh's landmarks (as an aligned source is parsed) the
  // upper half of each lies outside their band.
  const Parsed p = parse_clip("clip_lp_d10_woman_selfie_talking.mp4", 150, true);
  // The hair over her forehead's corners beside the raised brows is no fringe over them.
  std::printf("d10 hair just above the brows: %.2f %.2f\n", p.model.hair_above_brows[0], p.model.hair_above_brows[1]);
  CHECK_FALSE(p.model.brows_under_hair[0]);
  CHECK_FALSE(p.model.brows_under_hair[1]);
  for (const auto& [what, r] : {std::pair{"left brow", cv::Rect(190, 181, 36, 11)}, std::pair{"right brow", cv::Rect(290, 170, 40, 10)}}) {
    const cv::Mat region = rects(p.image.size(), {r});
    print_parts((std::string("d10 150 ") + what).c_str(), p.parse, region);
    CHECK(part_fraction(p.parse, region, {FacePart::Brows}) >= 0.8);
    CHECK(part_fraction(p.parse, region, {FacePart::Hair}) <= 0.1);
  }
}

TEST_CASE("d10 frame 150: the hair's edge down beside her left brow's outer end is hair, not brow") {
  // Past the brow's tail her dark hair runs down the temple beside the eye,
  // as dark as the brow and touching it: read as brow, it was kept in the
  // composite as a hook off the new brow's end.
  const Parsed p = parse_clip("clip_lp_d10_woman_selfie_talking.mp4", 150, true);
  const cv::Mat edge = rects(p.image.size(), {cv::Rect(341, 192, 14, 24)});
  print_parts("d10 150 hair beside the left brow's end", p.parse, edge);
  CHECK(part_fraction(p.parse, edge, {FacePart::Brows}) <= 0.05);
  // The brow's own tail, just inside, stays brow.
  const cv::Mat tail = rects(p.image.size(), {cv::Rect(318, 172, 14, 8)});
  print_parts("d10 150 left brow's tail", p.parse, tail);
  CHECK(part_fraction(p.parse, tail, {FacePart::Brows}) >= 0.6);
}

TEST_CASE("d13 frame 175: the thinning strands at his hairline are hair, the forehead below them skin") {
  // His hair ends in strands over the skin: mixed pixels darker than the
  // forehead that a colour alone reads as shaded skin. Taken for skin, the
  // strands came into the composite, and the seam's differences there lit a
  // pale band along the cut.
  for (const bool mesh_only : {false, true}) {
    const Parsed p = parse_clip("clip_lp_d13_man_glasses_phone_talking.mp4", 175, mesh_only);
    const cv::Mat tips = rects(p.image.size(), {cv::Rect(300, 336, 30, 12), cv::Rect(445, 338, 45, 12)});
    print_parts(mesh_only ? "d13 175 strand tips (mesh)" : "d13 175 strand tips", p.parse, tips);
    CHECK(part_fraction(p.parse, tips, {FacePart::Hair}) >= 0.6);
    const cv::Mat forehead = rects(p.image.size(), {cv::Rect(300, 372, 150, 25)});
    print_parts(mesh_only ? "d13 175 forehead (mesh)" : "d13 175 forehead", p.parse, forehead);
    CHECK(part_fraction(p.parse, forehead, {FacePart::Skin}) >= 0.95);
  }
}
