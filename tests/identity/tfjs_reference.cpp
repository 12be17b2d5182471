#include "tests/identity/tfjs_reference.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace fbtest {

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open");
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// NHWC activations of one image: h x w x c.
struct Act {
  int h = 0, w = 0, c = 0;
  std::vector<double> v;
  Act() = default;
  Act(int h_, int w_, int c_) : h(h_), w(w_), c(c_), v(static_cast<size_t>(h_) * w_ * c_, 0.0) {}
  double& at(int y, int x, int k) { return v[(static_cast<size_t>(y) * w + x) * c + k]; }
  double at(int y, int x, int k) const { return v[(static_cast<size_t>(y) * w + x) * c + k]; }
};

const RefTensor& get(const std::map<std::string, RefTensor>& w, const std::string& name) {
  const auto it = w.find(name);
  if (it == w.end()) throw std::runtime_error("reference: no tensor " + name);
  return it->second;
}

// tf.conv2d(x, filters HWIO, strides, padding) + bias, then scale(): x * weights + biases
// (convLayer.ts), relu if asked. TF padding: 'valid' none; 'same' out = ceil(in / s),
// total = max((out - 1) * s + k - in, 0), top/left = floor(total / 2).
Act conv_layer(const Act& x, const std::map<std::string, RefTensor>& w, const std::string& prefix, int stride,
               bool same, bool relu) {
  const RefTensor& f = get(w, prefix + "/conv/filters");
  const RefTensor& b = get(w, prefix + "/conv/bias");
  const RefTensor& sw = get(w, prefix + "/scale/weights");
  const RefTensor& sb = get(w, prefix + "/scale/biases");
  const int kh = f.shape[0], kw = f.shape[1], ci = f.shape[2], co = f.shape[3];
  if (ci != x.c) throw std::runtime_error("reference: " + prefix + " input channels differ");
  int oh, ow, pt = 0, pl = 0;
  if (same) {
    oh = (x.h + stride - 1) / stride;
    ow = (x.w + stride - 1) / stride;
    pt = std::max((oh - 1) * stride + kh - x.h, 0) / 2;
    pl = std::max((ow - 1) * stride + kw - x.w, 0) / 2;
  } else {
    oh = (x.h - kh + stride) / stride;  // ceil((in - k + 1) / s)
    ow = (x.w - kw + stride) / stride;
  }
  Act y(oh, ow, co);
  std::vector<double> acc(static_cast<size_t>(co));
  for (int oy = 0; oy < oh; ++oy)
    for (int ox = 0; ox < ow; ++ox) {
      std::fill(acc.begin(), acc.end(), 0.0);
      for (int r = 0; r < kh; ++r) {
        const int iy = oy * stride + r - pt;
        if (iy < 0 || iy >= x.h) continue;
        for (int s = 0; s < kw; ++s) {
          const int ix = ox * stride + s - pl;
          if (ix < 0 || ix >= x.w) continue;
          for (int i = 0; i < ci; ++i) {
            const double xv = x.at(iy, ix, i);
            const double* fr = &f.v[((static_cast<size_t>(r) * kw + s) * ci + i) * co];
            for (int o = 0; o < co; ++o) acc[static_cast<size_t>(o)] += xv * fr[o];
          }
        }
      }
      for (int o = 0; o < co; ++o) {
        const size_t u = static_cast<size_t>(o);
        double v = (acc[u] + b.v[u]) * sw.v[u] + sb.v[u];
        y.at(oy, ox, o) = relu ? std::max(v, 0.0) : v;
      }
    }
  return y;
}

// tf.maxPool / tf.avgPool, 'valid'.
Act pool(const Act& x, int k, int stride, bool max) {
  const int oh = (x.h - k + stride) / stride, ow = (x.w - k + stride) / stride;
  Act y(oh, ow, x.c);
  for (int oy = 0; oy < oh; ++oy)
    for (int ox = 0; ox < ow; ++ox)
      for (int c = 0; c < x.c; ++c) {
        double a = max ? -INFINITY : 0.0;
        for (int r = 0; r < k; ++r)
          for (int s = 0; s < k; ++s) {
            const double v = x.at(oy * stride + r, ox * stride + s, c);
            a = max ? std::max(a, v) : a + v;
          }
        y.at(oy, ox, c) = max ? a : a / (k * k);
      }
  return y;
}

Act relu(Act x) {
  for (auto& v : x.v) v = std::max(v, 0.0);
  return x;
}

// residualLayer.ts residual(): relu(convNoRelu(conv(x)) + x).
Act residual(const Act& x, const std::map<std::string, RefTensor>& w, const std::string& p) {
  Act out = conv_layer(conv_layer(x, w, p + "/conv1", 1, true, true), w, p + "/conv2", 1, true, false);
  for (size_t i = 0; i < out.v.size(); ++i) out.v[i] += x.v[i];
  return relu(std::move(out));
}

// residualLayer.ts residualDown(): convDown (stride 2, 'valid') + convNoRelu; the
// shortcut is avgPool(2, 2, 'valid') of x, zero channels appended when the width
// doubles; when the conv output is one smaller, a zero row (bottom) and a zero
// column (right) are appended to it.
Act residual_down(const Act& x, const std::map<std::string, RefTensor>& w, const std::string& p) {
  Act out = conv_layer(conv_layer(x, w, p + "/conv1", 2, false, true), w, p + "/conv2", 1, true, false);
  const Act pooled = pool(x, 2, 2, false);
  if (pooled.h != out.h || pooled.w != out.w) {
    Act padded(out.h + 1, out.w + 1, out.c);
    for (int y = 0; y < out.h; ++y)
      for (int xx = 0; xx < out.w; ++xx)
        for (int c = 0; c < out.c; ++c) padded.at(y, xx, c) = out.at(y, xx, c);
    out = std::move(padded);
  }
  if (pooled.h != out.h || pooled.w != out.w) throw std::runtime_error("reference: residualDown shapes");
  if (out.c != pooled.c && out.c != 2 * pooled.c) throw std::runtime_error("reference: residualDown channels");
  for (int y = 0; y < out.h; ++y)
    for (int xx = 0; xx < out.w; ++xx)
      for (int c = 0; c < pooled.c; ++c) out.at(y, xx, c) += pooled.at(y, xx, c);  // the rest: + 0
  return relu(std::move(out));
}

// NetInput.toBatchTensor(150, true): padToSquare (centred: round(diff / 2) zero
// rows/columns appended after, the rest before), then resizeBilinear(150, 150,
// alignCorners = false, halfPixelCenters = false) if not 150x150 already.
Act to_batch_tensor(const cv::Mat& rgb) {
  cv::Mat f;
  rgb.convertTo(f, CV_64FC3);
  const int h = f.rows, w = f.cols, n = std::max(h, w), diff = std::abs(h - w);
  const int append = static_cast<int>(std::floor(diff * 0.5 + 0.5)), prepend = diff - append;
  Act sq(n, n, 3);
  const int oy = h < w ? prepend : 0, ox = w < h ? prepend : 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) sq.at(y + oy, x + ox, c) = f.at<cv::Vec3d>(y, x)[c];
  constexpr int kSize = 150;
  if (n == kSize) return sq;
  Act out(kSize, kSize, 3);
  const double ratio = static_cast<double>(n) / kSize;
  for (int y = 0; y < kSize; ++y) {
    const double sy = ratio * y;
    const int y0 = std::max(0, static_cast<int>(std::floor(sy))), y1 = std::min(n - 1, static_cast<int>(std::ceil(sy)));
    const double fy = sy - y0;
    for (int x = 0; x < kSize; ++x) {
      const double sx = ratio * x;
      const int x0 = std::max(0, static_cast<int>(std::floor(sx))), x1 = std::min(n - 1, static_cast<int>(std::ceil(sx)));
      const double fx = sx - x0;
      for (int c = 0; c < 3; ++c) {
        const double top = sq.at(y0, x0, c) + (sq.at(y0, x1, c) - sq.at(y0, x0, c)) * fx;
        const double bot = sq.at(y1, x0, c) + (sq.at(y1, x1, c) - sq.at(y1, x0, c)) * fx;
        out.at(y, x, c) = top + (bot - top) * fy;
      }
    }
  }
  return out;
}

}  // namespace

std::map<std::string, RefTensor> load_tfjs_reference(const std::string& dir) {
  const nlohmann::json m = nlohmann::json::parse(slurp(dir + "/face_recognition_model-weights_manifest.json"));
  std::map<std::string, RefTensor> out;
  for (const auto& group : m) {
    std::string bin;
    for (const auto& p : group["paths"]) bin += slurp(dir + "/" + p.get<std::string>());
    size_t off = 0;
    for (const auto& e : group["weights"]) {
      RefTensor t;
      size_t n = 1;
      for (const auto& d : e["shape"]) t.shape.push_back(d.get<int>()), n *= static_cast<size_t>(d.get<int>());
      t.v.resize(n);
      if (e.contains("quantization")) {
        // tfjs-core io.decodeWeights: uint8 -> v * scale + min (this model has no other kind).
        const auto& q = e["quantization"];
        if (q["dtype"] != "uint8") throw std::runtime_error("reference: only uint8 quantisation expected");
        const double s = q["scale"].get<double>(), mn = q["min"].get<double>();
        for (size_t i = 0; i < n; ++i)
          t.v[i] = static_cast<float>(static_cast<unsigned char>(bin[off + i]) * s + mn);  // JS: double, stored float32
        off += n;
      } else {
        for (size_t i = 0; i < n; ++i) {
          float f;
          std::memcpy(&f, bin.data() + off + 4 * i, 4);
          t.v[i] = f;
        }
        off += 4 * n;
      }
      out[e["name"].get<std::string>()] = std::move(t);
    }
    if (off != bin.size()) throw std::runtime_error("reference: shard size differs from the manifest");
  }
  return out;
}

std::vector<double> tfjs_reference_descriptor(const std::map<std::string, RefTensor>& w, const cv::Mat& rgb,
                                              double divisor) {
  // FaceRecognitionNet.forwardInput: normalize(x, meanRgb).div(255).
  Act x = to_batch_tensor(rgb);
  const double mean[3] = {122.782, 117.001, 104.298};
  for (int y = 0; y < x.h; ++y)
    for (int xx = 0; xx < x.w; ++xx)
      for (int c = 0; c < 3; ++c) x.at(y, xx, c) = (x.at(y, xx, c) - mean[c]) / divisor;

  Act out = conv_layer(x, w, "conv32_down", 2, false, true);  // convDown: 7x7 stride 2 'valid', relu
  out = pool(out, 3, 2, true);                                 // maxPool(3, 2, 'valid')
  for (const char* p : {"conv32_1", "conv32_2", "conv32_3"}) out = residual(out, w, p);
  out = residual_down(out, w, "conv64_down");
  for (const char* p : {"conv64_1", "conv64_2", "conv64_3"}) out = residual(out, w, p);
  out = residual_down(out, w, "conv128_down");
  for (const char* p : {"conv128_1", "conv128_2"}) out = residual(out, w, p);
  out = residual_down(out, w, "conv256_down");
  for (const char* p : {"conv256_1", "conv256_2"}) out = residual(out, w, p);
  out = residual_down(out, w, "conv256_down_out");

  // out.mean([1, 2]), then matMul(globalAvg, fc) with fc [256][128].
  const RefTensor& fc = get(w, "fc");
  std::vector<double> avg(static_cast<size_t>(out.c), 0.0);
  for (int y = 0; y < out.h; ++y)
    for (int xx = 0; xx < out.w; ++xx)
      for (int c = 0; c < out.c; ++c) avg[static_cast<size_t>(c)] += out.at(y, xx, c) / (out.h * out.w);
  const int n_out = fc.shape[1];
  std::vector<double> d(static_cast<size_t>(n_out), 0.0);
  for (int i = 0; i < fc.shape[0]; ++i)
    for (int o = 0; o < n_out; ++o)
      d[static_cast<size_t>(o)] += avg[static_cast<size_t>(i)] * fc.v[static_cast<size_t>(i) * n_out + o];
  return d;
}

}  // namespace fbtest
