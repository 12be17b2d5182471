// The only translation unit of pipeline/identity that includes dlib (dlib/dnn.h
// costs ~30 s of compile time): the network type, loading, describe(), and the
// TF.js -> dlib conversion, which must fill exactly this type.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <type_traits>

#include <dlib/dnn.h>
#include <dlib/image_processing/full_object_detection.h>
#include <dlib/image_transforms/interpolation.h>
#include <dlib/opencv/cv_image.h>

#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/common/paths.h"
#include "pipeline/identity/identity.h"
#include "pipeline/identity/internal.h"
#include "pipeline/identity/tfjs_weights.h"

namespace facebooth {

namespace {

// dlib's examples/dnn_face_recognition_ex.cpp, verbatim: the deployed form of
// dlib_face_recognition_resnet_model_v1 (ResNet-29, affine_ in place of bn_).
// clang-format off
template <template <int,template<typename>class,int,typename> class block, int N, template<typename>class BN, typename SUBNET>
using residual = dlib::add_prev1<block<N,BN,1,dlib::tag1<SUBNET>>>;

template <template <int,template<typename>class,int,typename> class block, int N, template<typename>class BN, typename SUBNET>
using residual_down = dlib::add_prev2<dlib::avg_pool<2,2,2,2,dlib::skip1<dlib::tag2<block<N,BN,2,dlib::tag1<SUBNET>>>>>>;

template <int N, template <typename> class BN, int stride, typename SUBNET>
using block  = BN<dlib::con<N,3,3,1,1,dlib::relu<BN<dlib::con<N,3,3,stride,stride,SUBNET>>>>>;

template <int N, typename SUBNET> using ares      = dlib::relu<residual<block,N,dlib::affine,SUBNET>>;
template <int N, typename SUBNET> using ares_down = dlib::relu<residual_down<block,N,dlib::affine,SUBNET>>;

template <typename SUBNET> using alevel0 = ares_down<256,SUBNET>;
template <typename SUBNET> using alevel1 = ares<256,ares<256,ares_down<256,SUBNET>>>;
template <typename SUBNET> using alevel2 = ares<128,ares<128,ares_down<128,SUBNET>>>;
template <typename SUBNET> using alevel3 = ares<64,ares<64,ares<64,ares_down<64,SUBNET>>>>;
template <typename SUBNET> using alevel4 = ares<32,ares<32,ares<32,SUBNET>>>;

using anet_type = dlib::loss_metric<dlib::fc_no_bias<128,dlib::avg_pool_everything<
                            alevel0<
                            alevel1<
                            alevel2<
                            alevel3<
                            alevel4<
                            dlib::max_pool<3,3,2,2,dlib::relu<dlib::affine<dlib::con<32,7,7,2,2,
                            dlib::input_rgb_image_sized<150>
                            >>>>>>>>>>>>;
// clang-format on

template <typename T> struct is_con : std::false_type {};
template <long a, long b, long c, int d, int e, int f, int g>
struct is_con<dlib::con_<a, b, c, d, e, f, g>> : std::true_type {};

// The TF.js port's layer names in forward order (src/faceRecognitionNet/
// FaceRecognitionNet.ts), one per con_+affine_ pair of anet_type, input first.
std::vector<std::string> tfjs_conv_prefixes() {
  std::vector<std::string> p{"conv32_down"};
  for (const char* r : {"conv32_1", "conv32_2", "conv32_3", "conv64_down", "conv64_1", "conv64_2", "conv64_3",
                        "conv128_down", "conv128_1", "conv128_2", "conv256_down", "conv256_1", "conv256_2",
                        "conv256_down_out"}) {
    p.push_back(std::string(r) + "/conv1");
    p.push_back(std::string(r) + "/conv2");
  }
  return p;
}

// The parameters of anet_type's computational layers, input first
// (visit_layers walks output first). Pointers into the net's own tensors.
struct Span {
  float* p;
  size_t n;
};
struct Layers {
  std::vector<Span> con;                      // filters (O x I x H x W) then biases (O)
  std::vector<long> con_filters;              // O of each
  std::vector<std::pair<Span, Span>> affine;  // gamma, beta (CONV_MODE: one per channel)
  Span fc{nullptr, 0};                        // num_inputs x 128, row-major
};

Layers layers_of(anet_type& net) {
  Layers l;
  const auto span = [](dlib::tensor&& t) { return Span{t.host(), t.size()}; };  // an alias view into params
  dlib::visit_computational_layers(net, [&](auto& d) {
    using T = std::decay_t<decltype(d)>;
    if constexpr (is_con<T>::value) {
      l.con.push_back(Span{d.get_layer_params().host(), d.get_layer_params().size()});
      l.con_filters.push_back(d.num_filters());
    } else if constexpr (std::is_same_v<T, dlib::affine_>) {
      l.affine.emplace_back(span(d.get_gamma()), span(d.get_beta()));
    } else if constexpr (std::is_same_v<T, dlib::fc_<128, dlib::FC_NO_BIAS>>) {
      l.fc = Span{d.get_layer_params().host(), d.get_layer_params().size()};
    }
  });
  std::reverse(l.con.begin(), l.con.end());
  std::reverse(l.con_filters.begin(), l.con_filters.end());
  std::reverse(l.affine.begin(), l.affine.end());
  return l;
}

// The filter counts anet_type must have, input first: 32 (7x7), 6x32, 8x64, 6x128, 8x256.
std::vector<long> expected_filters() {
  std::vector<long> f{32};
  for (auto [n, count] : {std::pair{32L, 6}, {64L, 8}, {128L, 6}, {256L, 8}}) f.insert(f.end(), count, n);
  return f;
}

dlib::matrix<dlib::rgb_pixel> to_dlib_rgb(const cv::Mat& rgb) {
  dlib::matrix<dlib::rgb_pixel> m(rgb.rows, rgb.cols);
  for (int y = 0; y < rgb.rows; ++y) {
    const auto* row = rgb.ptr<cv::Vec3b>(y);
    for (int x = 0; x < rgb.cols; ++x) m(y, x) = dlib::rgb_pixel(row[x][0], row[x][1], row[x][2]);
  }
  return m;
}

void require_bgr(const cv::Mat& bgr) {
  if (bgr.empty() || bgr.type() != CV_8UC3) throw Error("describe", "expected a non-empty CV_8UC3 BGR image");
}

dlib::matrix<dlib::rgb_pixel> extract(const cv::Mat& bgr, const dlib::chip_details& d) {
  const dlib::cv_image<dlib::bgr_pixel> img(bgr);
  dlib::matrix<dlib::rgb_pixel> chip;
  dlib::extract_image_chip(img, d, chip);
  return chip;
}

dlib::matrix<dlib::rgb_pixel> chip_of(const cv::Mat& bgr, const std::array<cv::Point2f, 68>& lm) {
  require_bgr(bgr);
  // dlib's landmarks are whole pixels and get_face_chip_details only takes those;
  // ours are sub-pixel. The chip is a similarity fit (equivariant to scaling the
  // image plane), so fit on the points scaled by kSub, rounded, and scale the
  // chip rectangle back: dlib's chip, to 1/kSub px.
  constexpr double kSub = 256;
  std::vector<dlib::point> parts;
  parts.reserve(lm.size());
  for (const auto& p : lm) parts.emplace_back(std::lround(p.x * kSub), std::lround(p.y * kSub));
  dlib::chip_details d = dlib::get_face_chip_details(dlib::full_object_detection(dlib::rectangle(), parts),
                                                     identity_internal::kChipSize, 0.25);
  // Centre and size scale; the corners do not (dlib's drectangle width is r - l + 1).
  d.rect = dlib::centered_drect(dlib::dcenter(d.rect) / kSub, d.rect.width() / kSub, d.rect.height() / kSub);
  return extract(bgr, d);
}

FaceDescriptor to_descriptor(const dlib::matrix<float, 0, 1>& v) {
  FaceDescriptor d{};
  for (long i = 0; i < 128; ++i) d[static_cast<size_t>(i)] = v(i);
  return d;
}

}  // namespace

struct FaceDescriptorNet::Impl {
  anet_type net;  // dlib keeps layer outputs inside the net: describe() is const but not thread-safe
};

std::string FaceDescriptorNet::default_descriptor_path() { return find_data_file("face_descriptor.dat"); }

FaceDescriptorNet::FaceDescriptorNet(const std::string& path) : impl_(std::make_unique<Impl>()) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw Error(path, "face descriptor network not found (scripts/setup makes it: facebooth model descriptor)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, "cannot open the face descriptor network for reading");
  try {
    dlib::deserialize(impl_->net, in);
  } catch (const std::exception&) {
    throw Error(path, "not dlib's ResNet face descriptor network (dlib_face_recognition_resnet_model_v1)");
  }
  const Layers l = layers_of(impl_->net);
  if (l.con_filters != expected_filters() || l.fc.n != 256 * 128)
    throw Error(path, "not dlib's ResNet face descriptor network (layer sizes differ)");
}

FaceDescriptorNet::~FaceDescriptorNet() = default;
FaceDescriptorNet::FaceDescriptorNet(FaceDescriptorNet&&) noexcept = default;
FaceDescriptorNet& FaceDescriptorNet::operator=(FaceDescriptorNet&&) noexcept = default;

FaceDescriptor FaceDescriptorNet::describe(const cv::Mat& bgr, const std::array<cv::Point2f, 68>& landmarks) const {
  return to_descriptor(impl_->net(chip_of(bgr, landmarks)));
}

std::vector<FaceDescriptor> FaceDescriptorNet::describe(
    const std::vector<cv::Mat>& bgr, const std::vector<std::array<cv::Point2f, 68>>& landmarks) const {
  if (bgr.size() != landmarks.size())
    throw Error("describe", std::to_string(bgr.size()) + " images but " + std::to_string(landmarks.size()) +
                                " landmark sets");
  std::vector<dlib::matrix<dlib::rgb_pixel>> chips;
  chips.reserve(bgr.size());
  for (size_t i = 0; i < bgr.size(); ++i) chips.push_back(chip_of(bgr[i], landmarks[i]));
  std::vector<FaceDescriptor> out;
  out.reserve(chips.size());
  if (chips.empty()) return out;
  for (const auto& v : impl_->net(chips)) out.push_back(to_descriptor(v));
  return out;
}

void convert_tfjs_face_descriptor(const std::string& tfjs_dir, const std::string& output_path) {
  using identity_internal::TfjsTensor;
  const std::string manifest = (std::filesystem::path(tfjs_dir) / identity_internal::kTfjsManifest).string();
  std::map<std::string, const TfjsTensor*> by_name;
  const std::vector<TfjsTensor> tensors = identity_internal::read_tfjs_weights(tfjs_dir, identity_internal::kTfjsManifest);
  for (const auto& t : tensors) by_name[t.name] = &t;
  size_t used = 0;
  const auto take = [&](const std::string& name, const std::vector<int>& shape) -> const TfjsTensor& {
    const auto it = by_name.find(name);
    if (it == by_name.end()) throw Error(manifest, "no tensor " + name + " (not face-api's face_recognition_model?)");
    if (it->second->shape != shape) {
      std::string want, got;
      for (int s : shape) want += (want.empty() ? "" : "x") + std::to_string(s);
      for (int s : it->second->shape) got += (got.empty() ? "" : "x") + std::to_string(s);
      throw Error(manifest, name + " is " + got + ", dlib's network needs " + want);
    }
    ++used;
    return *it->second;
  };

  anet_type net;
  // affine_() defaults to FC_MODE (one gamma per element); the deployed network is
  // per-channel (what bn_con becomes). Set that before setup allocates the params.
  dlib::visit_computational_layers(net, [](auto& d) {
    if constexpr (std::is_same_v<std::decay_t<decltype(d)>, dlib::affine_>) d = dlib::affine_(dlib::CONV_MODE);
  });
  net(dlib::matrix<dlib::rgb_pixel>(identity_internal::kChipSize, identity_internal::kChipSize));  // setup: allocates every layer
  const Layers l = layers_of(net);
  const std::vector<std::string> prefixes = tfjs_conv_prefixes();
  if (l.con.size() != prefixes.size() || l.affine.size() != prefixes.size() || l.fc.n != 256 * 128)
    throw Error(output_path, "internal: anet_type does not have 29 con/affine pairs");

  long in_channels = 3;
  for (size_t i = 0; i < prefixes.size(); ++i) {
    const long o = l.con_filters[i];
    const int k = i == 0 ? 7 : 3;
    if (static_cast<long>(l.con[i].n) != o * in_channels * k * k + o)  // filters O*I*k*k, then O biases
      throw Error(output_path, "internal: unexpected con_ size at " + prefixes[i]);
    const TfjsTensor& w = take(prefixes[i] + "/conv/filters", {k, k, int(in_channels), int(o)});
    const TfjsTensor& b = take(prefixes[i] + "/conv/bias", {int(o)});
    const TfjsTensor& s = take(prefixes[i] + "/scale/weights", {int(o)});
    const TfjsTensor& t = take(prefixes[i] + "/scale/biases", {int(o)});
    // face-api normalises the input as (rgb - mean) / 255, dlib's input layer as
    // (rgb - mean) / 256 (same means): the first convolution absorbs 256/255, so
    // the converted net reproduces the TF.js descriptor exactly.
    const double in_gain = i == 0 ? 256.0 / 255.0 : 1.0;
    float* p = l.con[i].p;
    // TF.js HWIO [r][c][i][o] -> dlib [o][i][r][c]; both are correlations.
    for (long oo = 0; oo < o; ++oo)
      for (long ii = 0; ii < in_channels; ++ii)
        for (int r = 0; r < k; ++r)
          for (int c = 0; c < k; ++c)
            p[((oo * in_channels + ii) * k + r) * k + c] =
                static_cast<float>(in_gain * w.values[static_cast<size_t>(((r * k + c) * in_channels + ii) * o + oo)]);
    std::copy(b.values.begin(), b.values.end(), p + o * in_channels * k * k);
    // conv -> +bias -> *scale + offset (the port's folded batch norm) = dlib's con_ then affine_ (gamma, beta).
    std::copy(s.values.begin(), s.values.end(), l.affine[i].first.p);
    std::copy(t.values.begin(), t.values.end(), l.affine[i].second.p);
    in_channels = o;
  }
  const TfjsTensor& fc = take("fc", {256, 128});  // [in][out], as dlib's fc_ params (num_inputs x num_outputs)
  std::copy(fc.values.begin(), fc.values.end(), l.fc.p);
  if (used != tensors.size())
    throw Error(manifest, std::to_string(tensors.size() - used) + " tensors that dlib's network does not have");

  net.clean();  // no layer outputs in the file
  AtomicFile out(output_path);
  {
    std::ofstream f(out.temp_path(), std::ios::binary);
    if (!f) throw Error(output_path, "cannot open for writing");
    dlib::serialize(net, f);
    f.flush();
    if (!f) throw Error(output_path, "write failed (disk full?)");
  }
  out.commit();
}

namespace identity_internal {

namespace {
cv::Mat to_cv_rgb(const dlib::matrix<dlib::rgb_pixel>& chip) {
  cv::Mat rgb(static_cast<int>(chip.nr()), static_cast<int>(chip.nc()), CV_8UC3);
  for (int y = 0; y < rgb.rows; ++y)
    for (int x = 0; x < rgb.cols; ++x) {
      const dlib::rgb_pixel& p = chip(y, x);
      rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(p.red, p.green, p.blue);
    }
  return rgb;
}
}  // namespace

cv::Mat face_chip_rgb(const cv::Mat& bgr, const std::array<cv::Point2f, 68>& landmarks) {
  return to_cv_rgb(chip_of(bgr, landmarks));
}

cv::Mat dlib_face_chip_rgb(const cv::Mat& bgr, const std::array<cv::Point2f, 68>& landmarks) {
  require_bgr(bgr);
  std::vector<dlib::point> parts;
  for (const auto& p : landmarks) parts.emplace_back(std::lround(p.x), std::lround(p.y));
  return to_cv_rgb(extract(bgr, dlib::get_face_chip_details(dlib::full_object_detection(dlib::rectangle(), parts),
                                                             kChipSize, 0.25)));
}

std::vector<FaceDescriptor> describe_chips(const std::string& dat_path, const std::vector<cv::Mat>& rgb_chips) {
  anet_type net;
  try {
    dlib::deserialize(dat_path) >> net;
  } catch (const std::exception&) {
    throw Error(dat_path, "not dlib's ResNet face descriptor network");
  }
  std::vector<dlib::matrix<dlib::rgb_pixel>> chips;
  for (const auto& c : rgb_chips) {
    if (c.type() != CV_8UC3 || c.rows != kChipSize || c.cols != kChipSize)
      throw Error("describe_chips", "expected 150x150 CV_8UC3 RGB chips");
    chips.push_back(to_dlib_rgb(c));
  }
  std::vector<FaceDescriptor> out;
  for (const auto& v : net(chips)) out.push_back(to_descriptor(v));
  return out;
}

}  // namespace identity_internal

}  // namespace facebooth
