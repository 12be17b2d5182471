// The conversion, checked three ways: the converted dlib network against the
// hand-written TF.js forward pass (tfjs_reference.cpp) on synthetic, noise and
// real face chips; that reference against the real TF.js (golden numbers); and
// the files/errors the converter and loader promise.
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/identity/internal.h"
#include "tests/identity/identity_test_util.h"
#include "tests/identity/tfjs_reference.h"

using namespace facebooth;
namespace fs = std::filesystem;

namespace {

// The synthetic image tfjs_golden.mjs feeds the real TF.js (R,G,B).
cv::Mat synthetic_rgb(int h, int w) {
  cv::Mat m(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        m.at<cv::Vec3b>(y, x)[c] = static_cast<uchar>((x * 7 + y * 13 + c * 61 + ((x * y) % 17) * 5) % 256);
  return m;
}

// face-api 1.7.15, tfjs-core CPU backend, synthetic_rgb(150, 150) (tfjs_golden.mjs).
const facebooth::FaceDescriptor kTfjs150x150 = {
    -0.0924846530f, 0.149713308f, 0.0597100928f, -0.0282144658f, -0.0290503632f, -0.0504757613f, -0.0587732680f, 0.00767002907f,
    0.123646654f, 0.00948702451f, 0.245409027f, -0.00396946585f, -0.241745755f, -0.0651930422f, -0.0226718187f, 0.0950408578f,
    -0.159677103f, -0.0525866933f, -0.118488625f, -0.131661594f, 0.0496734604f, 0.0188539196f, -0.0253255442f, -0.0243361853f,
    -0.100823581f, -0.256722331f, -0.0610418469f, -0.131886780f, 0.0785960257f, -0.172607586f, 0.0179285668f, -0.0229004603f,
    -0.179769501f, -0.0941104889f, -0.0239923485f, -0.00268388586f, -0.00192407682f, -0.0570834167f, 0.136775494f, -0.0134326527f,
    -0.0940114483f, -0.0219816584f, -0.0121430103f, 0.255555689f, 0.200624317f, 0.0572936535f, -0.0188900642f, -0.0430084392f,
    0.0174901243f, -0.241872996f, 0.00178770430f, 0.143892303f, 0.0632932931f, 0.110151000f, 0.0497376844f, -0.146763816f,
    -0.00460500689f, 0.0513200648f, -0.137434393f, 0.0131952791f, -0.00594346784f, -0.120526843f, -0.0591290072f, -0.116767928f,
    0.225789815f, 0.0471838824f, -0.0767229050f, -0.122528419f, 0.150867298f, -0.109236807f, -0.0146236466f, 0.103849687f,
    -0.0800403133f, -0.134107813f, -0.225507632f, 0.119305357f, 0.347345084f, 0.156438395f, -0.161078304f, 0.0403346308f,
    -0.146965221f, -0.0452808812f, -0.000550799945f, -0.0108317388f, -0.0487166457f, -0.00166280346f, -0.0576337613f, 0.0528735556f,
    0.163992181f, -0.0870897546f, 0.00135876052f, 0.152591780f, -0.0669041872f, 0.0258841310f, 0.00216158549f, -0.0237413011f,
    -0.0877715424f, 0.0108819148f, -0.0404480286f, -0.0288516618f, 0.127234057f, -0.126995027f, 0.0297166985f, 0.0970120355f,
    -0.128337398f, 0.0658730268f, 0.0183797758f, -0.0371206887f, 0.0267873108f, 0.0227878466f, -0.0471617915f, -0.0630057603f,
    0.224099517f, -0.221972570f, 0.281855494f, 0.213407055f, 0.00439397618f, 0.116553351f, 0.0392553732f, 0.118546873f,
    -0.0567531809f, -0.0124660442f, -0.114161447f, -0.0507390946f, 0.0192181766f, 0.000526373100f, 0.0128567293f, -0.00949873030f,
};

// face-api 1.7.15, tfjs-core CPU backend, synthetic_rgb(131, 173) (tfjs_golden.mjs).
const facebooth::FaceDescriptor kTfjs131x173 = {
    -0.0705893040f, 0.137755901f, 0.0663471967f, -0.0132389851f, -0.0517973006f, -0.0559659488f, -0.0699772835f, -0.00763944071f,
    0.106905989f, 0.00526908180f, 0.255296677f, -0.0112918913f, -0.242687330f, -0.0608950555f, -0.0114713637f, 0.0917923898f,
    -0.142317146f, -0.0293368064f, -0.116246901f, -0.115548067f, 0.0487077050f, -0.00202653487f, 0.00599141186f, -0.0154191712f,
    -0.113973938f, -0.272235900f, -0.0864412934f, -0.137589112f, 0.0807916299f, -0.184488609f, 0.0200452600f, 0.000930612674f,
    -0.163824990f, -0.0641948879f, -0.0274184383f, 0.0226494446f, -0.0117588248f, -0.0803661048f, 0.166950718f, -0.0170251448f,
    -0.113679245f, -0.0176647566f, -0.0254592132f, 0.250275761f, 0.197180644f, 0.0321557112f, 0.0231076144f, -0.0421776138f,
    0.0269498862f, -0.238120556f, -0.00661446247f, 0.161700964f, 0.0431733914f, 0.0964907855f, 0.0573902950f, -0.117192805f,
    0.0162978806f, 0.0776587948f, -0.146823004f, 0.00948066171f, 0.0166266505f, -0.129068986f, -0.0538779907f, -0.104467340f,
    0.204839215f, 0.0722883567f, -0.0721826404f, -0.108299300f, 0.149906754f, -0.128854677f, -0.0270879436f, 0.0945235416f,
    -0.0991743878f, -0.148087755f, -0.251190037f, 0.0986729562f, 0.367044866f, 0.172046050f, -0.146917537f, 0.0484984815f,
    -0.137071177f, -0.0516060628f, 0.00836071465f, 0.00234333449f, -0.0641307607f, 0.00311451522f, -0.0693482384f, 0.0894432217f,
    0.182002977f, -0.0962093547f, 0.0354302414f, 0.157640800f, -0.0560015254f, 0.0273912176f, -0.00868839864f, -0.0218283590f,
    -0.0810022950f, -0.000172576503f, -0.0357091837f, -0.00610832544f, 0.128401905f, -0.143367410f, 0.0405060537f, 0.0935796499f,
    -0.166891411f, 0.0640335083f, 0.0132753346f, -0.0622202270f, 0.0255747233f, 0.00612677401f, -0.0543680079f, -0.0347632542f,
    0.232524872f, -0.229220495f, 0.266157597f, 0.225944474f, 0.000676846597f, 0.104511246f, 0.0520576164f, 0.118972264f,
    -0.0630752817f, -0.0455778055f, -0.119741648f, -0.0521971509f, 0.00856213551f, 0.0165688973f, -0.000791691651f, -0.0175823830f,
};

const std::map<std::string, fbtest::RefTensor>& reference_weights() {
  static const auto w = fbtest::load_tfjs_reference(fbtest::face_api_dir());
  return w;
}

double max_abs_diff(const std::vector<double>& a, const FaceDescriptor& b) {
  REQUIRE(a.size() == b.size());
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

double norm(const FaceDescriptor& d) {
  double s = 0;
  for (float v : d) s += double(v) * v;
  return std::sqrt(s);
}

}  // namespace

TEST_CASE("the hand-written reference reproduces the real TF.js descriptors", "[identity][convert]") {
  const auto& w = reference_weights();
  REQUIRE(w.size() == 117);  // 1 conv + 14 residual blocks x 8 + fc
  const auto d150 = fbtest::tfjs_reference_descriptor(w, synthetic_rgb(150, 150));
  const auto d131 = fbtest::tfjs_reference_descriptor(w, synthetic_rgb(131, 173));  // pad to square + resize
  const double e150 = max_abs_diff(d150, kTfjs150x150), e131 = max_abs_diff(d131, kTfjs131x173);
  std::printf("reference vs TF.js (float32 CPU backend): max |diff| %.2e (150x150), %.2e (131x173, padded+resized)\n",
              e150, e131);
  CHECK(e150 < 1e-5);
  CHECK(e131 < 1e-5);
  // Not vacuous: the two inputs give clearly different descriptors.
  CHECK(descriptor_distance(kTfjs150x150, kTfjs131x173) > 0.05f);
}

TEST_CASE("the converted dlib network reproduces face-api's TF.js forward pass", "[identity][convert]") {
  const auto& w = reference_weights();
  // Four kinds of chip: the synthetic pattern, uniform noise, and the two real faces
  // cut the way describe() cuts them.
  std::vector<cv::Mat> chips{synthetic_rgb(150, 150)};
  cv::Mat noise(150, 150, CV_8UC3);
  cv::RNG rng(20240611);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  chips.push_back(noise);
  for (const char* photo : {"astronaut.png", "messi5.jpg"}) {
    const cv::Mat bgr = fbtest::read_photo(photo);
    chips.push_back(identity_internal::face_chip_rgb(bgr, fbtest::landmarks_of(bgr, photo)));
  }
  const std::vector<FaceDescriptor> got = identity_internal::describe_chips(fbtest::converted_net_path(), chips);
  REQUIRE(got.size() == chips.size());
  double worst = 0;
  for (size_t i = 0; i < chips.size(); ++i) {
    const auto ref = fbtest::tfjs_reference_descriptor(w, chips[i]);
    const double e = max_abs_diff(ref, got[i]);
    std::printf("dlib vs reference, chip %zu: max |diff| %.2e (|d| = %.4f)\n", i, e, norm(got[i]));
    CHECK(e < 1e-5);
    worst = std::max(worst, e);
  }
  std::printf("dlib vs reference: worst max |diff| %.2e over %zu chips\n", worst, chips.size());
  // And against the real TF.js directly.
  const double eg = fbtest::max_abs_diff(got[0], kTfjs150x150);
  std::printf("dlib vs TF.js golden (150x150): max |diff| %.2e\n", eg);
  CHECK(eg < 1e-5);
}

TEST_CASE("describe() is the chip plus the forward pass", "[identity][convert]") {
  const cv::Mat bgr = fbtest::read_photo("astronaut.png");
  const auto lm = fbtest::landmarks_of(bgr, "astronaut.png");
  const cv::Mat chip = identity_internal::face_chip_rgb(bgr, lm);
  REQUIRE(chip.rows == 150);
  REQUIRE(chip.cols == 150);
  // The chip is dlib's aligned face: landmarks re-fitted on it put the eye
  // centres (36-41, 42-47) where dlib's mean face — get_face_chip_details'
  // template at padding 0.25 — has them, (47.5, 46.6) and (100.5, 46.6), up to
  // this face's own proportions.
  cv::Mat chip_bgr;
  cv::cvtColor(chip, chip_bgr, cv::COLOR_RGB2BGR);
  const auto on_chip = fbtest::landmarks_of(chip_bgr, "the astronaut chip");
  cv::Point2f le(0, 0), re(0, 0);
  for (int i = 36; i < 42; ++i) le += on_chip[static_cast<size_t>(i)] / 6.0f;
  for (int i = 42; i < 48; ++i) re += on_chip[static_cast<size_t>(i)] / 6.0f;
  std::printf("chip eyes: (%.1f, %.1f) (%.1f, %.1f); template (47.5, 46.6) (100.5, 46.6)\n", le.x, le.y, re.x, re.y);
  CHECK(cv::norm(le - cv::Point2f(47.5f, 46.6f)) < 4.0);
  CHECK(cv::norm(re - cv::Point2f(100.5f, 46.6f)) < 4.0);
  const FaceDescriptor a = fbtest::descriptor_net().describe(bgr, lm);
  const FaceDescriptor b = identity_internal::describe_chips(fbtest::converted_net_path(), {chip}).front();
  CHECK(fbtest::max_abs_diff(a, b) < 1e-6);
}

TEST_CASE("the sub-pixel chip is dlib's chip", "[identity][convert]") {
  // face_chip_rgb fits get_face_chip_details on the points scaled by 256 and
  // scales the result back; on whole-pixel landmarks that must be dlib's own
  // chip, pixel for pixel (up to one level of interpolation rounding).
  for (const char* photo : {"astronaut.png", "messi5.jpg"}) {
    const cv::Mat bgr = fbtest::read_photo(photo);
    auto lm = fbtest::landmarks_of(bgr, photo);
    for (auto& p : lm) p = cv::Point2f(std::round(p.x), std::round(p.y));
    cv::Mat diff;
    cv::absdiff(identity_internal::face_chip_rgb(bgr, lm), identity_internal::dlib_face_chip_rgb(bgr, lm), diff);
    double worst = 0;
    cv::minMaxLoc(diff.reshape(1), nullptr, &worst);
    std::printf("%s: sub-pixel chip vs dlib's chip on whole-pixel landmarks: max |diff| %.0f levels\n", photo, worst);
    CHECK(worst <= 1.0);
    // Not vacuous: moving every landmark by half a pixel moves the chip.
    auto moved = lm;
    for (auto& p : moved) p += cv::Point2f(0.5f, 0.0f);
    cv::absdiff(identity_internal::face_chip_rgb(bgr, moved), identity_internal::dlib_face_chip_rgb(bgr, lm), diff);
    CHECK(cv::mean(diff.reshape(1))[0] > 0.5);
  }
}

TEST_CASE("dlib's /256 input scaling against face-api's /255 (folded into the first convolution)",
          "[identity][convert]") {
  // The converter makes dlib reproduce TF.js, which divides by 255; dlib's own
  // input layer divides by 256. What the other choice would have given:
  const auto& w = reference_weights();
  const cv::Mat bgr = fbtest::read_photo("astronaut.png");
  const cv::Mat chip = identity_internal::face_chip_rgb(bgr, fbtest::landmarks_of(bgr, "astronaut.png"));
  const auto d255 = fbtest::tfjs_reference_descriptor(w, chip, 255.0);
  const auto d256 = fbtest::tfjs_reference_descriptor(w, chip, 256.0);
  double s = 0;
  for (size_t i = 0; i < d255.size(); ++i) s += (d255[i] - d256[i]) * (d255[i] - d256[i]);
  std::printf("descriptor distance /255 vs /256 input scaling: %.4f (threshold 0.6)\n", std::sqrt(s));
  CHECK(std::sqrt(s) > 0);      // it does change the numbers ...
  CHECK(std::sqrt(s) < 0.05);   // ... far below what separates people
}

TEST_CASE("the converted file is dlib's network and the default path finds it", "[identity][convert]") {
  const std::string path = fbtest::converted_net_path();
  const auto size = fs::file_size(path);
  std::printf("%s: %ju bytes\n", path.c_str(), static_cast<uintmax_t>(size));
  CHECK(size > 22'000'000);  // 5.6 M float parameters
  CHECK(size < 24'000'000);
  // No temporary left beside it (AtomicFile).
  int others = 0;
  for (const auto& e : fs::directory_iterator(fs::path(path).parent_path()))
    others += e.path().filename() != "face_descriptor.dat";
  CHECK(others == 0);

  const fs::path share = fbtest::scratch_dir() / "share";
  fs::create_directories(share);
  fs::copy_file(path, share / "face_descriptor.dat", fs::copy_options::overwrite_existing);
  const char* old = std::getenv("FACEBOOTH_DATA_DIR");
  const std::string saved = old ? old : "";
  ::setenv("FACEBOOTH_DATA_DIR", share.c_str(), 1);
  CHECK(FaceDescriptorNet::default_descriptor_path() == (share / "face_descriptor.dat").string());
  const FaceDescriptorNet net;  // default argument
  const cv::Mat bgr = fbtest::read_photo("messi5.jpg");
  const auto lm = fbtest::landmarks_of(bgr, "messi5.jpg");
  CHECK(fbtest::max_abs_diff(net.describe(bgr, lm), fbtest::descriptor_net().describe(bgr, lm)) == 0.0);
  if (old) ::setenv("FACEBOOTH_DATA_DIR", saved.c_str(), 1);
  else ::unsetenv("FACEBOOTH_DATA_DIR");
}

TEST_CASE("loading and converting fail with one line naming the file", "[identity][convert]") {
  const fs::path dir = fbtest::scratch_dir() / "bad";
  fs::create_directories(dir);
  const std::string missing = (dir / "nope.dat").string();
  CHECK_THROWS_WITH(FaceDescriptorNet(missing), Catch::StartsWith(missing + ": ") && Catch::Contains("not found"));

  // A dlib file of another kind: the 68-point shape predictor.
  CHECK_THROWS_WITH(FaceDescriptorNet(FACEBOOTH_DLIB_LANDMARKS),
                    Catch::StartsWith(std::string(FACEBOOTH_DLIB_LANDMARKS) + ": ") &&
                        Catch::Contains("not dlib's ResNet face descriptor"));
  const std::string junk = (dir / "junk.dat").string();
  std::ofstream(junk) << "not a network\n";
  CHECK_THROWS_WITH(FaceDescriptorNet(junk), Catch::StartsWith(junk + ": "));

  // Converter: no manifest; a truncated weights file; the output never appears.
  const std::string out = (dir / "out.dat").string();
  CHECK_THROWS_WITH(convert_tfjs_face_descriptor(dir.string(), out),
                    Catch::Contains("face_recognition_model-weights_manifest.json: cannot open"));
  fs::copy_file(fbtest::face_api_dir() + "/face_recognition_model-weights_manifest.json",
                dir / "face_recognition_model-weights_manifest.json");
  {
    std::ifstream in(fbtest::face_api_dir() + "/face_recognition_model.bin", std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    bytes.resize(bytes.size() - 1000);
    std::ofstream(dir / "face_recognition_model.bin", std::ios::binary) << bytes;
  }
  CHECK_THROWS_WITH(convert_tfjs_face_descriptor(dir.string(), out),
                    Catch::Contains("face_recognition_model.bin: shorter than the manifest says"));
  CHECK_FALSE(fs::exists(out));
  // Another face-api net's manifest (tensors of a different network).
  std::ofstream(dir / "face_recognition_model-weights_manifest.json")
      << R"([{"paths": [], "weights": []}])";
  CHECK_THROWS_WITH(convert_tfjs_face_descriptor(dir.string(), out), Catch::Contains("no tensor conv32_down/conv/filters"));
  CHECK_FALSE(fs::exists(out));
}
