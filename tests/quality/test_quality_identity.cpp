// The identity figures on two people's photos (astronaut.png, messi5.jpg from
// .cache/photos) with the face descriptor network. Fails, naming the file,
// when the network (share/facebooth/face_descriptor.dat) or a photo is missing:
// it never passes by skipping.
#include <catch2/catch.hpp>

#include <filesystem>

#include <opencv2/imgcodecs.hpp>

#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"
#include "pipeline/landmarks/landmarks.h"
#include "pipeline/quality/quality.h"

using namespace facebooth;

namespace {

FaceFrame photo_face(const std::string& name, LandmarkDetector& det) {
  const std::string path = std::string(FACEBOOTH_CACHE_DIR) + "/photos/" + name;
  if (!std::filesystem::is_regular_file(path)) FAIL(path << " is missing: run scripts/setup (it fetches the photos)");
  FaceFrame f;
  f.image = cv::imread(path, cv::IMREAD_COLOR);
  std::vector<cv::Rect2f> faces;
  for (int up = 0; up <= 1 && faces.empty(); ++up) faces = det.detect_faces(f.image, up);
  REQUIRE(!faces.empty());
  f.landmarks = det.fit(f.image, faces[0]).pt;
  f.mask = landmark_hull_mask(f.image.size(), *f.landmarks);
  return f;
}

}  // namespace

TEST_CASE("quality: identity of a result against two people's photos") {
  std::unique_ptr<FaceDescriptorNet> net;
  try {
    net = std::make_unique<FaceDescriptorNet>();
  } catch (const Error& e) {
    FAIL("the face descriptor network is needed (scripts/setup makes share/facebooth/face_descriptor.dat): "
         << e.what());
  }
  LandmarkDetector det(FACEBOOTH_DLIB_LANDMARKS);
  const FaceFrame astronaut = photo_face("astronaut.png", det), messi = photo_face("messi5.jpg", det);
  QualityOptions o;
  o.flicker = false;

  SECTION("the target itself is the target's person") {
    QualityMeter m(o, net.get());
    m.add_source_face(astronaut, true);
    m.add_target_face(messi, true);
    m.add_result(messi.image, messi);
    const QualityReport r = m.finish();
    REQUIRE(r.identity);
    CHECK(r.identity_frames == 1);
    CHECK(r.distance_to_target == Approx(0).margin(1e-6));  // the same pixels, the same landmarks
    CHECK(r.distance_to_source > 0.6);                      // dlib's different-person threshold
    CHECK(r.reference_distance == Approx(r.distance_to_source));
    CHECK(r.nearer_source_fraction == 0);
    CHECK(r.min_margin < -0.6);
    CHECK(r.identity_worst_frame == 0);  // the one result frame
  }
  SECTION("the source's face swapped in moves the result towards the source") {
    // classic_swap keeps the target's face outline, hair and jaw (the descriptor's
    // chip sees them), so how far it gets depends on the pair; both directions
    // must move the result away from the target and towards the source.
    for (const bool reverse : {false, true}) {
      const FaceFrame& src = reverse ? messi : astronaut;
      const FaceFrame& tgt = reverse ? astronaut : messi;
      QualityMeter m(o, net.get());
      m.add_source_face(src, true);
      m.add_target_face(tgt, true);
      const cv::Mat swapped = classic_swap(src.image, *src.landmarks, tgt.image, *tgt.landmarks);
      m.add_result(swapped, tgt);
      const QualityReport r = m.finish();
      REQUIRE(r.identity);
      INFO((reverse ? "messi -> astronaut" : "astronaut -> messi") << ": to source " << r.distance_to_source
           << ", to target " << r.distance_to_target << ", source to target " << r.reference_distance);
      // Measured: astronaut -> messi 0.75 to the source, 0.57 to the target; messi -> astronaut 0.61, 0.62;
      // the two people are 0.83 apart.
      CHECK(r.distance_to_source < r.reference_distance - 0.05);  // nearer the source than the target itself is
      CHECK(r.distance_to_target > 0.4);                          // no longer the target's face
    }
  }
  SECTION("stride: every Nth face frame is described") {
    o.identity_stride = 3;
    QualityMeter m(o, net.get());
    m.add_source_face(astronaut, true);
    m.add_target_face(messi, true);
    for (int t = 0; t < 7; ++t) m.add_result(messi.image, messi);
    CHECK(m.finish().identity_frames == 3);  // frames 0, 3, 6
  }
}
