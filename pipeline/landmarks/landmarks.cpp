// The only translation unit that includes dlib (each dlib include costs
// 6-15 s of compile time); everything else sees OpenCV types only.
#include "pipeline/landmarks/landmarks.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <vector>

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/opencv/cv_image.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/landmarks/resample.h"

namespace facebooth {

namespace {

// dlib's 68-point regression-tree cascade (Kazemi & Sullivan 2014) read from
// dlib's own file and evaluated with dlib's own arithmetic — the same feature
// pixels (dlib's similarity fit and point rounding, what
// impl::extract_feature_pixel_values computes), the same split tests, the
// leaves added in the same order, so the same points as
// dlib::shape_predictor::operator() bit for bit — but laid out flat:
// dlib keeps every tree's splits and each of its leaves in heap blocks of
// their own, so a fit by dlib's evaluator waits ~6 ms on memory. Here a
// level's splits are one array (~90 KB), every leaf index of a level is found
// first, then the leaves (544 B each) are added with the next ones prefetched.
class Cascade {
 public:
  // dlib's shape_predictor serialisation (version 1); dlib::serialization_error
  // or std::runtime_error on anything else.
  void load(std::istream& in);
  unsigned long num_parts() const { return static_cast<unsigned long>(initial_shape_.size() / 2); }
  // The 68 points in `crop`'s pixels, starting from the mean shape in `rect`.
  dlib::full_object_detection operator()(const landmarks_detail::CropView& crop, const dlib::rectangle& rect) const;

 private:
  struct Split {
    uint32_t idx1, idx2;
    float thresh;
  };
  struct Level {
    size_t trees = 0, splits_per_tree = 0, leaves_per_tree = 0;
    std::vector<Split> splits;  // tree-major
    std::vector<float> leaves;  // [tree][leaf][dims]
    std::vector<unsigned long> anchor_idx;
    std::vector<dlib::vector<float, 2>> deltas;
  };
  dlib::matrix<float, 0, 1> initial_shape_;
  std::vector<Level> levels_;
};

void Cascade::load(std::istream& in) {
  int version = 0;
  dlib::deserialize(version, in);
  if (version != 1) throw dlib::serialization_error("unexpected version of a shape_predictor");
  dlib::deserialize(initial_shape_, in);
  const size_t dims = static_cast<size_t>(initial_shape_.size());
  if (dims == 0 || dims % 2) throw dlib::serialization_error("shape_predictor: odd or empty initial shape");
  // forests: std::vector<std::vector<impl::regression_tree>>, as dlib writes
  // vectors (the size, then each element); one tree in dlib's form at a time.
  unsigned long levels = 0;
  dlib::deserialize(levels, in);
  if (levels > 1000) throw dlib::serialization_error("shape_predictor: absurd cascade depth");
  levels_.resize(levels);
  for (Level& l : levels_) {
    unsigned long trees = 0;
    dlib::deserialize(trees, in);
    if (trees > 100000) throw dlib::serialization_error("shape_predictor: absurd forest size");
    l.trees = trees;
    for (unsigned long t = 0; t < trees; ++t) {
      dlib::impl::regression_tree tree;
      deserialize(tree, in);
      if (t == 0) {
        l.splits_per_tree = tree.splits.size();
        l.leaves_per_tree = tree.leaf_values.size();
        l.splits.reserve(trees * l.splits_per_tree);
        l.leaves.reserve(trees * l.leaves_per_tree * dims);
      }
      if (tree.splits.size() != l.splits_per_tree || tree.leaf_values.size() != l.leaves_per_tree ||
          tree.leaf_values.size() != tree.splits.size() + 1)
        throw dlib::serialization_error("shape_predictor: trees of unequal or unbalanced shape");
      for (const auto& sp : tree.splits) l.splits.push_back({static_cast<uint32_t>(sp.idx1), static_cast<uint32_t>(sp.idx2), sp.thresh});
      for (const auto& leaf : tree.leaf_values) {
        if (static_cast<size_t>(leaf.size()) != dims) throw dlib::serialization_error("shape_predictor: leaf size");
        l.leaves.insert(l.leaves.end(), leaf.begin(), leaf.end());
      }
    }
  }
  std::vector<std::vector<unsigned long>> anchor_idx;
  std::vector<std::vector<dlib::vector<float, 2>>> deltas;
  dlib::deserialize(anchor_idx, in);
  dlib::deserialize(deltas, in);
  if (anchor_idx.size() != levels_.size() || deltas.size() != levels_.size())
    throw dlib::serialization_error("shape_predictor: pixel encodings for another number of levels");
  for (size_t i = 0; i < levels_.size(); ++i) {
    Level& l = levels_[i];
    if (anchor_idx[i].size() != deltas[i].size()) throw dlib::serialization_error("shape_predictor: anchors");
    for (unsigned long a : anchor_idx[i])
      if (a >= dims / 2) throw dlib::serialization_error("shape_predictor: anchor out of range");
    for (const Split& sp : l.splits)
      if (sp.idx1 >= deltas[i].size() || sp.idx2 >= deltas[i].size())
        throw dlib::serialization_error("shape_predictor: split feature out of range");
    l.anchor_idx = std::move(anchor_idx[i]);
    l.deltas = std::move(deltas[i]);
  }
}

dlib::full_object_detection Cascade::operator()(const landmarks_detail::CropView& crop,
                                                const dlib::rectangle& rect) const {
  dlib::matrix<float, 0, 1> current = initial_shape_;
  const size_t dims = static_cast<size_t>(current.size());
  const dlib::point_transform_affine to_image = dlib::impl::unnormalizing_tform(rect);
  std::vector<float> features;
  std::vector<uint32_t> leaf;
  for (const Level& l : levels_) {
    // The level's feature pixels: each at its anchor point of the current
    // shape plus its offset, turned and scaled as the current shape is from
    // the mean one (dlib's similarity fit), read from the crop (0 off it).
    const dlib::matrix<float, 2, 2> tform =
        dlib::matrix_cast<float>(dlib::impl::find_tform_between_shapes(initial_shape_, current).get_m());
    features.resize(l.deltas.size());
    for (size_t i = 0; i < features.size(); ++i) {
      const dlib::point p = to_image(tform * l.deltas[i] + dlib::impl::location(current, l.anchor_idx[i]));
      features[i] = crop.at(p.x(), p.y());
    }
    leaf.resize(l.trees);
    const size_t ns = l.splits_per_tree;
    for (size_t t = 0; t < l.trees; ++t) {
      const Split* sp = l.splits.data() + t * ns;
      size_t i = 0;
      while (i < ns) i = features[sp[i].idx1] - features[sp[i].idx2] > sp[i].thresh ? 2 * i + 1 : 2 * i + 2;
      leaf[t] = static_cast<uint32_t>(i - ns);
    }
    float* cs = &current(0);
    constexpr size_t kAhead = 4;  // leaves prefetched ahead of the one being added
    auto leaf_at = [&](size_t t) { return l.leaves.data() + (t * l.leaves_per_tree + leaf[t]) * dims; };
    for (size_t t = 0; t < l.trees; ++t) {
      if (t + kAhead < l.trees) {
        const char* p = reinterpret_cast<const char*>(leaf_at(t + kAhead));
        for (size_t b = 0; b < dims * sizeof(float); b += 64) __builtin_prefetch(p + b);
      }
      const float* lv = leaf_at(t);
      for (size_t j = 0; j < dims; ++j) cs[j] += lv[j];
    }
  }
  std::vector<dlib::point> parts(dims / 2);
  for (size_t i = 0; i < parts.size(); ++i) parts[i] = to_image(dlib::impl::location(current, i));
  return dlib::full_object_detection(rect, parts);
}

}  // namespace

struct LandmarkDetector::Impl {
  std::shared_ptr<const Cascade> predictor;  // immutable, shared by clones
  // dlib builds its HOG detector by decoding a compressed string (~0.3 s);
  // clones copy the decoded one (microseconds). The copy is each clone's own:
  // dlib's detector keeps scratch buffers, so one is not shared across threads.
  std::shared_ptr<const dlib::frontal_face_detector> decoded;
  dlib::frontal_face_detector detector;
};

namespace {

cv::Mat to_gray(const cv::Mat& img, const char* what) {
  if (img.empty() || img.depth() != CV_8U || (img.channels() != 1 && img.channels() != 3))
    throw Error(what, "expected a non-empty 8-bit BGR or gray image");
  if (img.channels() == 1) return img;
  cv::Mat gray;
  cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
  return gray;
}

dlib::rectangle to_dlib(const cv::Rect2f& r) {
  return dlib::rectangle(std::lround(r.x), std::lround(r.y), std::lround(r.x + r.width),
                         std::lround(r.y + r.height));
}

// One predictor run on `gray` viewed through the map p_img = p_crop / k + origin:
// the crop is resampled bilinearly (as warpAffine: integer = pixel centre, the
// same convention as dlib's points), so the predictor's whole-pixel output is
// 1/k px in the image.
std::array<cv::Point2f, kNumLandmarks> fit_on_crop(const Cascade& sp,
                                                  const cv::Mat& gray, const cv::Rect2f& box,
                                                  double k, cv::Point2d shift) {
  // The predictor reads pixels around the current shape, which reaches a
  // little beyond the box (chin, brows): half a box of margin is plenty.
  const double mx = 0.5 * box.width, my = 0.5 * box.height;
  const cv::Point2d origin(std::floor(box.x - mx) + shift.x, std::floor(box.y - my) + shift.y);
  const cv::Size size(static_cast<int>(std::ceil((box.width + 2 * mx + 2) * k)),
                      static_cast<int>(std::ceil((box.height + 2 * my + 2) * k)));
  // crop = k * (img - origin), 0 outside the image (dlib reads 0 there too):
  // warpAffine's bytes, read only where the predictor looks (resample.h).
  const landmarks_detail::CropView crop(gray, origin, k, size);
  const cv::Rect2f cbox(static_cast<float>(k * (box.x - origin.x)),
                        static_cast<float>(k * (box.y - origin.y)),
                        static_cast<float>(k * box.width), static_cast<float>(k * box.height));
  const dlib::full_object_detection det = sp(crop, to_dlib(cbox));
  std::array<cv::Point2f, kNumLandmarks> out{};
  for (int i = 0; i < kNumLandmarks; ++i) {
    const dlib::point p = det.part(static_cast<unsigned long>(i));
    out[static_cast<size_t>(i)] = cv::Point2f(static_cast<float>(p.x() / k + origin.x),
                                              static_cast<float>(p.y() / k + origin.y));
  }
  return out;
}

}  // namespace

LandmarkDetector::LandmarkDetector(const std::string& predictor_path) : impl_(std::make_unique<Impl>()) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(predictor_path, ec))
    throw Error(predictor_path, "dlib 68-point shape predictor not found (install libdlib-data)");
  // dlib decodes its HOG detector (~0.3 s) on a second thread while this one
  // reads the predictor (~0.6 s): a CLI run starts that much sooner.
  std::future<dlib::frontal_face_detector> hog =
      std::async(std::launch::async, [] { return dlib::get_frontal_face_detector(); });
  std::vector<char> buffer(1 << 20);  // the stream's reads in megabytes, not its default 8 KB
  std::ifstream in;
  in.rdbuf()->pubsetbuf(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  in.open(predictor_path, std::ios::binary);
  if (!in) throw Error(predictor_path, "cannot open the dlib shape predictor for reading");
  auto sp = std::make_shared<Cascade>();
  try {
    sp->load(in);
  } catch (const std::exception&) {
    // dlib's message is multi-line and internal; ours names the file.
    throw Error(predictor_path, "not a dlib shape predictor (corrupt or wrong file)");
  }
  if (sp->num_parts() != kNumLandmarks)
    throw Error(predictor_path, "shape predictor has " + std::to_string(sp->num_parts()) +
                                    " parts, expected 68 (iBUG)");
  impl_->predictor = std::move(sp);
  impl_->decoded = std::make_shared<const dlib::frontal_face_detector>(hog.get());
  impl_->detector = *impl_->decoded;
}

LandmarkDetector::LandmarkDetector(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LandmarkDetector::~LandmarkDetector() = default;
LandmarkDetector::LandmarkDetector(LandmarkDetector&&) noexcept = default;
LandmarkDetector& LandmarkDetector::operator=(LandmarkDetector&&) noexcept = default;

LandmarkDetector LandmarkDetector::clone() const {
  auto impl = std::make_unique<Impl>();
  impl->predictor = impl_->predictor;
  impl->decoded = impl_->decoded;
  impl->detector = *impl->decoded;
  return LandmarkDetector(std::move(impl));
}

std::vector<cv::Rect2f> LandmarkDetector::detect_faces(const cv::Mat& bgr, int upsample) {
  if (upsample < 0 || upsample > 3) throw Error("detect_faces", "upsample must be 0..3");
  cv::Mat gray = to_gray(bgr, "detect_faces");
  const double f = std::ldexp(1.0, upsample);
  if (upsample > 0) cv::resize(gray, gray, cv::Size(), f, f, cv::INTER_LINEAR);
  const dlib::cv_image<unsigned char> view(gray);
  const std::vector<dlib::rectangle> rects = impl_->detector(view);
  std::vector<cv::Rect2f> out;
  out.reserve(rects.size());
  for (const auto& r : rects) {
    // cv::resize maps upscaled pixel u to (u + 0.5) / f - 0.5.
    const auto back = [f](long u) { return static_cast<float>((static_cast<double>(u) + 0.5) / f - 0.5); };
    const float l = back(r.left()), t = back(r.top());
    out.emplace_back(l, t, back(r.right()) - l, back(r.bottom()) - t);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const cv::Rect2f& a, const cv::Rect2f& b) { return a.area() > b.area(); });
  return out;
}

Landmarks68 LandmarkDetector::fit(const cv::Mat& bgr, const cv::Rect2f& box, SubPixel method) const {
  if (!(box.width > 1 && box.height > 1)) throw Error("fit", "face box is empty");
  const cv::Mat gray = to_gray(bgr, "fit");
  const Cascade& sp = *impl_->predictor;
  Landmarks68 lm;
  lm.box = box;
  switch (method) {
    case SubPixel::kNone: lm.pt = fit_on_crop(sp, gray, box, 1.0, {0, 0}); break;
    case SubPixel::kUpscale2: lm.pt = fit_on_crop(sp, gray, box, 2.0, {0, 0}); break;
    case SubPixel::kUpscale4: lm.pt = fit_on_crop(sp, gray, box, 4.0, {0, 0}); break;
    case SubPixel::kShift4: {
      std::array<cv::Point2f, kNumLandmarks> sum{};
      for (int s = 0; s < 4; ++s) {
        const auto one = fit_on_crop(sp, gray, box, 1.0, {0.5 * (s & 1), 0.5 * (s >> 1)});
        for (int i = 0; i < kNumLandmarks; ++i) sum[static_cast<size_t>(i)] += one[static_cast<size_t>(i)];
      }
      for (auto& p : sum) p *= 0.25f;
      lm.pt = sum;
      break;
    }
  }
  return lm;
}

cv::Rect2f box_from_landmarks(const Landmarks68& lm) {
  // dlib's boxes are square. Model: centre = centroid + (kX, kY) * spread,
  // side = kSide * spread, spread = RMS distance of the 68 points from their
  // centroid (rotation-invariant). Constants: mean over dlib's own
  // detections and fits on generated frames of both fixture photos (tests/
  // landmarks, "measure: box_from_landmarks calibration": side 2.70-2.73,
  // x -0.035..0, y -0.13..-0.14 over 40 faces). kX is 0 by symmetry; what was
  // measured is the photos' slight yaw.
  constexpr double kSide = 2.72, kX = 0.0, kY = -0.14;
  cv::Point2d c(0, 0);
  for (const auto& p : lm.pt) c += cv::Point2d(p.x, p.y);
  c *= 1.0 / kNumLandmarks;
  double ss = 0;
  for (const auto& p : lm.pt) ss += (p.x - c.x) * (p.x - c.x) + (p.y - c.y) * (p.y - c.y);
  const double spread = std::sqrt(ss / kNumLandmarks);
  const double side = kSide * spread;
  const cv::Point2d centre = c + cv::Point2d(kX * spread, kY * spread);
  return cv::Rect2f(static_cast<float>(centre.x - side / 2), static_cast<float>(centre.y - side / 2),
                    static_cast<float>(side), static_cast<float>(side));
}

float inner_lip_gap(const Landmarks68& lm) {
  const auto d = [&](int a, int b) { return static_cast<float>(cv::norm(lm.pt[static_cast<size_t>(a)] - lm.pt[static_cast<size_t>(b)])); };
  return (d(62, 66) + d(61, 67) + d(63, 65)) / 3.0f;
}

}  // namespace facebooth
