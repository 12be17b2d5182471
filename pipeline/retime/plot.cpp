// The paper's Fig. 4: lower-lip motion of source and target, before and after retiming.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/retime/retime.h"

namespace facebooth {

namespace {

struct Curve {
  std::vector<double> t;  // seconds
  std::vector<float> y;
  cv::Scalar colour;
  std::string label;
};

void draw_panel(cv::Mat& img, cv::Rect box, const std::string& title, const std::vector<Curve>& curves, double t_max,
                float y_lo, float y_hi) {
  cv::rectangle(img, box, cv::Scalar(160, 160, 160), 1);
  cv::putText(img, title, {box.x + 8, box.y + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(40, 40, 40), 1, cv::LINE_AA);
  const double span = std::max(1e-9f, y_hi - y_lo);
  auto px = [&](double t, float y) {
    return cv::Point2d(box.x + 4 + (box.width - 8) * t / std::max(t_max, 1e-9),
                       box.y + box.height - 6 - (box.height - 36) * (y - y_lo) / span);
  };
  // Time ticks every second.
  for (int s = 0; s <= static_cast<int>(t_max); ++s) {
    const cv::Point2d p = px(s, y_lo);
    cv::line(img, {static_cast<int>(p.x), box.y + box.height - 4}, {static_cast<int>(p.x), box.y + box.height},
             cv::Scalar(120, 120, 120), 1);
    cv::putText(img, std::to_string(s) + "s", {static_cast<int>(p.x) + 2, box.y + box.height + 14},
                cv::FONT_HERSHEY_SIMPLEX, 0.38, cv::Scalar(90, 90, 90), 1, cv::LINE_AA);
  }
  int legend_x = box.x + box.width - 8;
  for (const Curve& c : curves) {
    int base = 0;
    legend_x -= 34 + cv::getTextSize(c.label, cv::FONT_HERSHEY_SIMPLEX, 0.45, 1, &base).width;
  }
  for (const Curve& c : curves) {
    for (size_t i = 1; i < c.y.size(); ++i)
      cv::line(img, px(c.t[i - 1], c.y[i - 1]), px(c.t[i], c.y[i]), c.colour, 2, cv::LINE_AA);
    cv::line(img, {legend_x, box.y + 15}, {legend_x + 20, box.y + 15}, c.colour, 2, cv::LINE_AA);
    cv::putText(img, c.label, {legend_x + 24, box.y + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(40, 40, 40), 1,
                cv::LINE_AA);
    int base = 0;
    legend_x += 34 + cv::getTextSize(c.label, cv::FONT_HERSHEY_SIMPLEX, 0.45, 1, &base).width;
  }
}

// Sample i at times[i] (the clip's frame times) where they fit, else at i / fps.
Curve curve(const std::vector<float>& y, double fps, const std::vector<double>& times, cv::Scalar colour,
            std::string label) {
  Curve c{{}, y, colour, std::move(label)};
  for (size_t i = 0; i < y.size(); ++i) c.t.push_back(times.size() == y.size() ? times[i] : static_cast<double>(i) / fps);
  return c;
}

}  // namespace

cv::Mat retime_plot(const std::vector<float>& source_y, const std::vector<float>& target_y, const RetimeMap& m) {
  if (source_y.empty() || target_y.empty()) throw Error("retime plot", "no lower-lip samples");
  const bool to_target = m.direction != RetimeDirection::TargetToSource;
  const std::vector<float>& driving = to_target ? target_y : source_y;
  const std::vector<float>& other = to_target ? source_y : target_y;
  if (m.map.size() != driving.size())
    throw Error("retime plot", "map has " + std::to_string(m.map.size()) + " entries, the " +
                                   (to_target ? "target" : "source") + " " + std::to_string(driving.size()) + " frames");
  std::vector<float> retimed;
  for (int k : m.map) retimed.push_back(other[static_cast<size_t>(std::clamp(k, 0, static_cast<int>(other.size()) - 1))]);

  const cv::Scalar red(40, 40, 220), blue(200, 90, 20);
  const Curve src = curve(source_y, m.source_fps, m.source_times_s, red, "source");
  const Curve tgt = curve(target_y, m.target_fps, m.target_times_s, blue, "target");
  const double drive_fps = to_target ? m.target_fps : m.source_fps;
  const Curve ret = curve(retimed, drive_fps, to_target ? m.target_times_s : m.source_times_s, to_target ? red : blue,
                          to_target ? "source, retimed" : "target, retimed");

  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (const auto* v : {&source_y, &target_y})
    for (float y : *v) lo = std::min(lo, y), hi = std::max(hi, y);
  const double t_max = std::max(src.t.back(), tgt.t.back());

  cv::Mat img(540, 960, CV_8UC3, cv::Scalar(255, 255, 255));
  char title[160];
  std::snprintf(title, sizeof title, "lower-lip centre, vertical: before retiming");
  draw_panel(img, {40, 20, 900, 220}, title, {src, tgt}, t_max, lo, hi);
  const char* dir = m.direction == RetimeDirection::SourceToTarget   ? "source -> target"
                    : m.direction == RetimeDirection::TargetToSource ? "target -> source"
                                                                     : "off";
  std::snprintf(title, sizeof title, "after retiming (%s, DTW cost %.3g)", dir, m.cost);
  draw_panel(img, {40, 285, 900, 220}, title, to_target ? std::vector<Curve>{ret, tgt} : std::vector<Curve>{src, ret},
             t_max, lo, hi);
  return img;
}

}  // namespace facebooth
