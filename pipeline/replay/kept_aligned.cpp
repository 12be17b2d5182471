// Kept alignments (stages.h): the first alignment's drawn pixels as runs,
// for the blend pass to restore instead of aligning again.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/replay/stages.h"

namespace facebooth {

namespace {

// xy in the coordinates of a window at `tl` (exact: whole pixels off floats under 2^24).
Eigen::Matrix2Xf in_window(const Eigen::Matrix2Xf& xy, const cv::Point& tl) {
  Eigen::Matrix2Xf out = xy;
  out.row(0).array() -= static_cast<float>(tl.x);
  out.row(1).array() -= static_cast<float>(tl.y);
  return out;
}

}  // namespace

cv::Rect drawn_box(const AlignedFrame& a) {
  const cv::Rect in_box = a.box & cv::Rect(0, 0, a.coverage.cols, a.coverage.rows);
  if (in_box.area() == 0) return {};
  const cv::Rect drawn = cv::boundingRect(a.coverage(in_box));
  return drawn.area() == 0 ? cv::Rect() : drawn + in_box.tl();
}

KeptAligned keep_aligned(const AlignedFrame& a) {
  KeptAligned k;
  k.box = drawn_box(a);
  if (k.box.area() == 0) return k;
  size_t count = 0;  // sized exactly first: the vectors are kept, many at once
  size_t run_count = 0;
  for (int y = 0; y < k.box.height; ++y) {
    const uint8_t* c = a.coverage.ptr<uint8_t>(k.box.y + y) + k.box.x;
    for (int x = 0; x < k.box.width; ++x) {
      count += c[x] != 0;
      run_count += c[x] != 0 && (x == 0 || c[x - 1] == 0);
    }
  }
  k.runs.reserve(run_count);
  k.pixels.reserve(count);
  for (int y = 0; y < k.box.height; ++y) {
    const uint8_t* c = a.coverage.ptr<uint8_t>(k.box.y + y) + k.box.x;
    const cv::Vec3b* p = a.image.ptr<cv::Vec3b>(k.box.y + y) + k.box.x;
    for (int x = 0; x < k.box.width;) {
      if (!c[x]) {
        ++x;
        continue;
      }
      const int x0 = x;
      while (x < k.box.width && c[x]) k.pixels.push_back(p[x++]);
      k.runs.push_back({y, x0, x - x0});
    }
  }
  return k;
}

size_t KeptAligned::bytes() const { return runs.capacity() * sizeof(runs[0]) + pixels.capacity() * sizeof(cv::Vec3b); }

AlignedFrame restore_aligned(const KeptAligned& k, const cv::Rect& window, const Eigen::Matrix2Xf& xy,
                             const std::vector<uint8_t>& visible) {
  if ((k.box & window) != k.box) throw Error("replay", "a kept alignment lies outside its composite window");
  const cv::Rect box = k.box - window.tl();
  AlignedFrame a;
  a.image = cv::Mat::zeros(window.size(), CV_8UC3);
  a.coverage = cv::Mat::zeros(window.size(), CV_8U);
  size_t at = 0;
  for (const auto& [y, x0, n] : k.runs) {
    std::copy_n(k.pixels.begin() + static_cast<std::ptrdiff_t>(at), n, a.image.ptr<cv::Vec3b>(box.y + y) + box.x + x0);
    std::fill_n(a.coverage.ptr<uint8_t>(box.y + y) + box.x + x0, n, uint8_t{255});
    at += static_cast<size_t>(n);
  }
  a.box = box;
  a.target_xy = in_window(xy, window.tl());
  a.visible = visible;
  return a;
}

AlignedFrame crop_aligned(const AlignedFrame& aligned, const cv::Rect& window) {
  AlignedFrame a;
  a.image = aligned.image(window).clone();
  a.coverage = aligned.coverage(window).clone();
  a.box = (aligned.box & window) - window.tl();
  a.target_xy = in_window(aligned.target_xy, window.tl());
  a.source_xy = aligned.source_xy;
  a.visible = aligned.visible;
  return a;
}

cv::Rect composite_window(const cv::Rect& drawn, const Eigen::Matrix2Xf& xy, const std::vector<uint8_t>& visible,
                          const std::array<cv::Point2f, 68>& target_landmarks, double iod_px, const Topology& topology,
                          const ParseModels* parse, cv::Size frame) {
  const cv::Rect whole(0, 0, frame.width, frame.height);
  const int grow = static_cast<int>(std::ceil(iod_px)) + 16;
  cv::Rect w(drawn.x - grow, drawn.y - grow, drawn.width + 2 * grow, drawn.height + 2 * grow);
  if (parse) {
    FaceInput source;  // as parse_aligned_source() reads it: the mesh's landmarks
    source.xy = xy;
    source.visible = visible;
    w |= parse_footprint(source, &topology, parse->source_options);
    FaceInput target;  // as parse_target() reads it: the tracked landmarks
    target.landmarks = target_landmarks;
    w |= parse_footprint(target, &topology, parse->target_options);
  }
  return w & whole;
}

}  // namespace facebooth
