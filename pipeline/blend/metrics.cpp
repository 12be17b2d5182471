// Image metrics of `facebooth eval`: PSNR inside a mask and
// motion-compensated temporal flicker relative to the target.
#include <cmath>
#include <limits>
#include <string>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "pipeline/blend/blend.h"
#include "pipeline/blend/face_flicker.h"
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

// One step t−1 → t: the flow F from grey(t) to grey(t−1) (p in t <-> p + F(p)
// in t−1), and the residuals of the target and each output under it.
struct Step {
  Residual target;
  std::vector<Residual> outputs;
};
Step measure_step(const cv::Mat& prev_target, const cv::Mat& prev_grey, const cv::Mat& target, const cv::Mat& grey,
                  const std::vector<cv::Mat>& prev_outputs, const std::vector<cv::Mat>& outputs, const cv::Mat& mask) {
  cv::Mat flow;
  cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM)->calc(grey, prev_grey, flow);
  Step st;
  accumulate(prev_target, target, flow, mask, st.target);
  st.outputs.resize(outputs.size());
  for (size_t i = 0; i < outputs.size(); ++i) accumulate(prev_outputs[i], outputs[i], flow, mask, st.outputs[i]);
  return st;
}

// A step's residuals into a meter's sums; `frame` (t) is the worst frame of
// an output whose step exceeds the target's own by the most so far.
void pool_step(const Step& st, FlickerPool& pool) {
  pool.target_sum += st.target.sum, pool.target_count += st.target.count;
  for (size_t i = 0; i < st.outputs.size(); ++i) {
    const Residual& r = st.outputs[i];
    pool.sum[i] += r.sum, pool.count[i] += r.count;
    if (r.count > 0) {
      const double excess = r.sum / r.count - (st.target.count > 0 ? st.target.sum / st.target.count : 0.0);
      if (excess > pool.worst_excess[i]) pool.worst_excess[i] = excess, pool.worst_frame[i] = pool.frames;
    }
  }
}

}  // namespace

bool repeats_frame(const cv::Mat& frame, const cv::Mat& previous, cv::Rect box, double level) {
  if (frame.size() != previous.size() || frame.type() != previous.type() || frame.depth() != CV_8U ||
      (frame.channels() != 1 && frame.channels() != 3))
    throw Error("blend", "repeats_frame: the two frames differ in size or type, or are not 8-bit grey or BGR");
  box &= cv::Rect(0, 0, frame.cols, frame.rows);
  if (box.empty()) return false;
  cv::Mat a = frame(box), b = previous(box), ga, gb, d;
  if (frame.channels() == 3) {
    cv::cvtColor(a, ga, cv::COLOR_BGR2GRAY);
    cv::cvtColor(b, gb, cv::COLOR_BGR2GRAY);
  } else {
    ga = a;
    gb = b;
  }
  cv::absdiff(ga, gb, d);
  return cv::mean(d)[0] <= level;
}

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

FlickerPool::FlickerPool(int outputs) {
  if (outputs < 1) throw Error("flicker", "need at least one output, got " + std::to_string(outputs));
  sum.assign(static_cast<size_t>(outputs), 0);
  count.assign(static_cast<size_t>(outputs), 0);
  worst_excess.assign(static_cast<size_t>(outputs), -1.0);
  worst_frame.assign(static_cast<size_t>(outputs), -1);
}

double FlickerPool::flicker(int output) const {
  if (output < 0 || static_cast<size_t>(output) >= sum.size()) throw Error("flicker", "no output " + std::to_string(output));
  if (frames < 2) throw Error("flicker", "need at least 2 frames, got " + std::to_string(frames));
  if (target_count == 0 || target_sum == 0)
    throw Error("flicker", "the target does not change inside the mask (nothing to compare with)");
  const size_t i = static_cast<size_t>(output);
  return (sum[i] / count[i]) / (target_sum / target_count);
}

int FlickerPool::worst(int output) const {
  if (output < 0 || static_cast<size_t>(output) >= sum.size()) throw Error("flicker", "no output " + std::to_string(output));
  return worst_frame[static_cast<size_t>(output)];
}

FlickerMeter::FlickerMeter(int outputs) : pool_(outputs) {}

void FlickerMeter::add(const cv::Mat& target, const std::vector<cv::Mat>& outputs, const cv::Mat& mask) {
  const std::string frame = "frame " + std::to_string(pool_.frames);
  if (outputs.size() != pool_.sum.size())
    throw Error("flicker", frame + ": " + std::to_string(outputs.size()) + " outputs for a meter of " + std::to_string(pool_.sum.size()));
  const cv::Size size = pool_.frames ? prev_target_.size() : target.size();
  if (target.type() != CV_8UC3 || target.size() != size) throw Error("flicker", frame + ": target is not 8-bit BGR of the first frame's size");
  for (const auto& o : outputs)
    if (o.type() != CV_8UC3 || o.size() != size) throw Error("flicker", frame + ": output is not 8-bit BGR of the target's size");
  if (!mask.empty() && (mask.type() != CV_8U || mask.size() != size)) throw Error("flicker", frame + ": mask is not CV_8U of the frame size");
  cv::Mat grey;
  cv::cvtColor(target, grey, cv::COLOR_BGR2GRAY);
  if (pool_.frames > 0) {
    const Step st = measure_step(prev_target_, prev_grey_, target, grey, prev_outputs_, outputs, mask);
    pool_step(st, pool_);
  }
  prev_target_ = target;
  prev_grey_ = grey;
  prev_outputs_ = outputs;
  ++pool_.frames;
}

double FlickerMeter::flicker(int output) const { return pool_.flicker(output); }
int FlickerMeter::worst_frame(int output) const { return pool_.worst(output); }

FaceFlickerMeter::FaceFlickerMeter(int outputs, int crop_side) : crop_side_(crop_side), pool_(outputs) {
  if (crop_side < 32) throw Error("flicker", "a face crop of " + std::to_string(crop_side) + " px is too small (32 at least)");
}

void FaceFlickerMeter::add(const cv::Mat& target, const std::vector<cv::Mat>& outputs, const cv::Mat& mask) {
  const std::string frame = "frame " + std::to_string(pool_.frames);
  if (outputs.size() != pool_.sum.size())
    throw Error("flicker", frame + ": " + std::to_string(outputs.size()) + " outputs for a meter of " + std::to_string(pool_.sum.size()));
  const cv::Size size = pool_.frames ? size_ : target.size();
  if (target.type() != CV_8UC3 || target.size() != size) throw Error("flicker", frame + ": target is not 8-bit BGR of the first frame's size");
  for (const auto& o : outputs)
    if (o.type() != CV_8UC3 || o.size() != size) throw Error("flicker", frame + ": output is not 8-bit BGR of the target's size");
  if (mask.type() != CV_8U || mask.size() != size) throw Error("flicker", frame + ": mask is not CV_8U of the frame size");
  const cv::Rect whole(0, 0, size.width, size.height);
  const cv::Rect box = cv::boundingRect(mask);
  if (pool_.frames > 0 && !box.empty() && !prev_kept_.empty()) {
    // One crop of both frames: the two faces' boxes, padded for the motion,
    // at least 32 px a side where the frame allows (the flow's pyramid);
    // within what was kept of frame t−1.
    cv::Rect crop = box | prev_box_;
    const int pad = std::max(4, std::max(crop.width, crop.height) / 10);
    const int grow_x = std::max(pad, (32 - crop.width + 1) / 2), grow_y = std::max(pad, (32 - crop.height + 1) / 2);
    crop = cv::Rect(crop.x - grow_x, crop.y - grow_y, crop.width + 2 * grow_x, crop.height + 2 * grow_y) & whole &
           prev_kept_;
    // Shrunk by a whole factor k (k×k block means: OpenCV's fast INTER_AREA
    // path, where a fractional factor took 5× as long), the crop trimmed to
    // whole blocks.
    const int k = crop.empty() ? 1 : (std::max(crop.width, crop.height) + crop_side_ - 1) / crop_side_;
    crop.width -= crop.width % k;
    crop.height -= crop.height % k;
    if (!crop.empty()) {
      const cv::Size small(crop.width / k, crop.height / k);
      auto shrink = [&](const cv::Mat& m, cv::Rect r, int interpolation) {
        cv::Mat out;
        if (k == 1) out = m(r).clone();
        else cv::resize(m(r), out, small, 0, 0, interpolation);
        return out;
      };
      const cv::Rect in_prev = crop - prev_kept_.tl();  // the crop in the kept part of frame t−1
      const cv::Mat pt = shrink(prev_target_, in_prev, cv::INTER_AREA), tt = shrink(target, crop, cv::INTER_AREA);
      const cv::Mat mk = shrink(mask, crop, cv::INTER_NEAREST);
      std::vector<cv::Mat> po, oo;
      for (size_t i = 0; i < outputs.size(); ++i) {
        po.push_back(shrink(prev_outputs_[i], in_prev, cv::INTER_AREA));
        oo.push_back(shrink(outputs[i], crop, cv::INTER_AREA));
      }
      cv::Mat pg, tg;
      cv::cvtColor(pt, pg, cv::COLOR_BGR2GRAY);
      cv::cvtColor(tt, tg, cv::COLOR_BGR2GRAY);
      const Step st = measure_step(pt, pg, tt, tg, po, oo, mk);
      pool_step(st, pool_);
    }
  }
  // What the next step may use of this frame: the latest face's box, padded
  // (a frame without a face keeps its pixels there, so the step onto the
  // next face, a tracking gap's end, is measured).
  size_ = size;
  if (!box.empty()) {
    prev_box_ = box;
    const int keep = std::max(16, std::max(box.width, box.height) / 4);
    prev_kept_ = cv::Rect(box.x - keep, box.y - keep, box.width + 2 * keep, box.height + 2 * keep) & whole;
  }
  if (!prev_kept_.empty()) {
    prev_target_ = target(prev_kept_).clone();
    prev_outputs_.resize(outputs.size());
    for (size_t i = 0; i < outputs.size(); ++i) prev_outputs_[i] = outputs[i](prev_kept_).clone();
  }
  ++pool_.frames;
}

double FaceFlickerMeter::flicker(int output) const { return pool_.flicker(output); }
int FaceFlickerMeter::worst_frame(int output) const { return pool_.worst(output); }

double temporal_flicker(const std::vector<cv::Mat>& output, const std::vector<cv::Mat>& target,
                        const std::vector<cv::Mat>& masks) {
  const size_t n = target.size();
  if (n < 2) throw Error("flicker", "need at least 2 frames, got " + std::to_string(n));
  if (output.size() != n) throw Error("flicker", std::to_string(output.size()) + " output frames for " + std::to_string(n) + " target frames");
  if (!masks.empty() && masks.size() != n) throw Error("flicker", std::to_string(masks.size()) + " masks for " + std::to_string(n) + " frames");
  FlickerMeter meter(1);
  for (size_t t = 0; t < n; ++t) meter.add(target[t], {output[t]}, masks.empty() ? cv::Mat() : masks[t]);
  return meter.flicker(0);
}

}  // namespace facebooth
