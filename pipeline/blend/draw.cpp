// The --debug picture of the membrane.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "pipeline/blend/blend.h"
#include "pipeline/common/error.h"

namespace facebooth {

cv::Mat draw_membrane(const BlendOutput& out) {
  if (out.image.empty() || out.membrane.size() != out.box.size() || out.region.size() != out.image.size())
    throw Error("draw membrane", "blend output is incomplete");
  cv::Mat magnitude = cv::Mat::zeros(out.image.size(), CV_32F);
  float peak = 0;
  for (int y = 0; y < out.box.height; ++y) {
    const auto* m = out.membrane.ptr<cv::Vec3f>(y);  // box-sized
    const auto* g = out.region.ptr<uint8_t>(y + out.box.y) + out.box.x;
    auto* a = magnitude.ptr<float>(y + out.box.y) + out.box.x;
    for (int x = 0; x < out.box.width; ++x) {
      a[x] = g[x] ? static_cast<float>(std::sqrt(m[x].dot(m[x]))) : 0.0f;
      peak = std::max(peak, a[x]);
    }
  }
  cv::Mat grey8;
  magnitude.convertTo(grey8, CV_8U, peak > 0 ? 255.0 / peak : 0.0);
  cv::Mat colour;
  cv::applyColorMap(grey8, colour, cv::COLORMAP_TURBO);
  cv::Mat picture;
  out.image.convertTo(picture, -1, 0.4);
  colour.copyTo(picture, out.region);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(out.region.clone(), contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE);
  cv::drawContours(picture, contours, -1, cv::Scalar(255, 255, 255), 1);
  char label[64];
  std::snprintf(label, sizeof label, "max |r| = %.1f", peak);
  cv::putText(picture, label, cv::Point(6, 18), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  return picture;
}

}  // namespace facebooth
