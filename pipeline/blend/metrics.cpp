// Image metrics of `facebooth eval` (issue 6, item 5): PSNR inside a mask and
// motion-compensated temporal flicker relative to the target.
#include <cmath>
#include <limits>
#include <string>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"

namespace facebooth {
namespace {

struct Residual {
  double sum = 0;
  double count = 0;
};

// Σ |next(p) − prev(p + F(p))| over mask pixels whose flow stays in the frame.
void accumulate(const cv::Mat& prev, const cv::Mat& next, const cv::Mat& flow, const cv::Mat& mask, Residual& r) {
  cv::Mat map(flow.size(), CV_32FC2);
  for (int y = 0; y < flow.rows; ++y) {
    const auto* f = flow.ptr<cv::Vec2f>(y);
    auto* m = map.ptr<cv::Vec2f>(y);
    for (int x = 0; x < flow.cols; ++x) m[x] = cv::Vec2f(static_cast<float>(x) + f[x][0], static_cast<float>(y) + f[x][1]);
  }
  cv::Mat warped;
  cv::remap(prev, warped, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  const int ch = next.channels();
  const float xmax = static_cast<float>(flow.cols - 1), ymax = static_cast<float>(flow.rows - 1);
  for (int y = 0; y < flow.rows; ++y) {
    const auto* m = map.ptr<cv::Vec2f>(y);
    const uint8_t* a = next.ptr<uint8_t>(y);
    const uint8_t* b = warped.ptr<uint8_t>(y);
    const uint8_t* k = mask.empty() ? nullptr : mask.ptr<uint8_t>(y);
    for (int x = 0; x < flow.cols; ++x) {
      if (k && !k[x]) continue;
      if (m[x][0] < 0 || m[x][1] < 0 || m[x][0] > xmax || m[x][1] > ymax) continue;
      for (int c = 0; c < ch; ++c) r.sum += std::abs(static_cast<int>(a[x * ch + c]) - static_cast<int>(b[x * ch + c]));
      r.count += ch;
    }
  }
}

}  // namespace

double psnr_inside(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  if (a.empty() || a.size() != b.size() || a.type() != b.type() || a.depth() != CV_8U)
    throw Error("psnr", "images differ in size or type, or are not 8-bit");
  if (mask.size() != a.size() || mask.type() != CV_8U) throw Error("psnr", "mask is not CV_8U of the images' size");
  const int ch = a.channels();
  double sq = 0, n = 0;
  for (int y = 0; y < a.rows; ++y) {
    const uint8_t* pa = a.ptr<uint8_t>(y);
    const uint8_t* pb = b.ptr<uint8_t>(y);
    const uint8_t* pm = mask.ptr<uint8_t>(y);
    for (int x = 0; x < a.cols; ++x) {
      if (!pm[x]) continue;
      for (int c = 0; c < ch; ++c) {
        const double d = static_cast<double>(pa[x * ch + c]) - pb[x * ch + c];
        sq += d * d;
      }
      n += ch;
    }
  }
  if (n == 0) throw Error("psnr", "mask is empty");
  if (sq == 0) return std::numeric_limits<double>::infinity();
  return 10 * std::log10(255.0 * 255.0 / (sq / n));
}

double temporal_flicker(const std::vector<cv::Mat>& output, const std::vector<cv::Mat>& target,
                        const std::vector<cv::Mat>& masks) {
  const size_t n = target.size();
  if (n < 2) throw Error("flicker", "need at least 2 frames, got " + std::to_string(n));
  if (output.size() != n) throw Error("flicker", std::to_string(output.size()) + " output frames for " + std::to_string(n) + " target frames");
  if (!masks.empty() && masks.size() != n) throw Error("flicker", std::to_string(masks.size()) + " masks for " + std::to_string(n) + " frames");
  const cv::Size size = target[0].size();
  for (size_t t = 0; t < n; ++t) {
    if (target[t].type() != CV_8UC3 || target[t].size() != size || output[t].type() != CV_8UC3 || output[t].size() != size)
      throw Error("flicker", "frame " + std::to_string(t) + " is not 8-bit BGR of the first frame's size");
    if (!masks.empty() && (masks[t].type() != CV_8U || masks[t].size() != size))
      throw Error("flicker", "mask " + std::to_string(t) + " is not CV_8U of the frame size");
  }
  auto dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
  Residual out_r, tgt_r;
  cv::Mat prev_grey, next_grey, flow;
  cv::cvtColor(target[0], prev_grey, cv::COLOR_BGR2GRAY);
  for (size_t t = 0; t + 1 < n; ++t) {
    cv::cvtColor(target[t + 1], next_grey, cv::COLOR_BGR2GRAY);
    dis->calc(next_grey, prev_grey, flow);  // p in t+1  ↔  p + F(p) in t
    const cv::Mat mask = masks.empty() ? cv::Mat() : masks[t + 1];
    accumulate(output[t], output[t + 1], flow, mask, out_r);
    accumulate(target[t], target[t + 1], flow, mask, tgt_r);
    std::swap(prev_grey, next_grey);
  }
  if (tgt_r.count == 0 || tgt_r.sum == 0) throw Error("flicker", "the target does not change inside the mask (nothing to compare with)");
  return (out_r.sum / out_r.count) / (tgt_r.sum / tgt_r.count);
}

}  // namespace facebooth
