// For people: the parse's labels over the frame (parse.h), and the share of
// a region that carries some labels (what the tests and figures read).
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/parse/parse.h"

namespace facebooth {

const char* part_name(FacePart p) {
  switch (p) {
    case FacePart::Background: return "background";
    case FacePart::Skin: return "skin";
    case FacePart::Brows: return "brows";
    case FacePart::Eyes: return "eyes";
    case FacePart::Lips: return "lips";
    case FacePart::Mouth: return "mouth";
    case FacePart::Hair: return "hair";
    case FacePart::FacialHair: return "facial hair";
    case FacePart::Glasses: return "glasses";
    case FacePart::Occluder: return "occluder";
  }
  return "?";
}

cv::Vec3b part_colour(FacePart p) {
  switch (p) {
    case FacePart::Background: return {0, 0, 0};
    case FacePart::Skin: return {140, 190, 240};
    case FacePart::Brows: return {0, 90, 160};
    case FacePart::Eyes: return {255, 255, 0};
    case FacePart::Lips: return {90, 40, 230};
    case FacePart::Mouth: return {120, 0, 120};
    case FacePart::Hair: return {0, 255, 0};
    case FacePart::FacialHair: return {255, 0, 160};
    case FacePart::Glasses: return {0, 0, 255};
    case FacePart::Occluder: return {255, 0, 0};
  }
  return {255, 255, 255};
}

cv::Mat draw_parse(const cv::Mat& frame, const FaceParse& parse) {
  if (frame.empty() || frame.type() != CV_8UC3) throw Error("parse", "the frame to draw on is not 8-bit BGR");
  if (parse.labels.size() != frame.size()) throw Error("parse", "the labels are not of the frame's size");
  cv::Mat out = frame.clone();
  for (int y = 0; y < out.rows; ++y) {
    const uint8_t* l = parse.labels.ptr<uint8_t>(y);
    cv::Vec3b* p = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < out.cols; ++x) {
      const auto part = static_cast<FacePart>(l[x]);
      if (part == FacePart::Background || part == FacePart::Skin) continue;
      const cv::Vec3b c = part_colour(part);
      for (int k = 0; k < 3; ++k) p[x][k] = static_cast<uint8_t>((p[x][k] + c[k] + 1) / 2);
    }
  }
  if (!parse.box.empty()) cv::rectangle(out, parse.box, {128, 128, 128}, 1);
  const double s = std::max(0.35, out.rows / 1400.0);
  for (int i = 2; i < kFacePartCount; ++i) {
    const cv::Point at(6, static_cast<int>(8 + (i - 1) * 30 * s));
    const cv::Vec3b c = part_colour(static_cast<FacePart>(i));
    cv::putText(out, part_name(static_cast<FacePart>(i)), at, cv::FONT_HERSHEY_SIMPLEX, s, cv::Scalar(c[0], c[1], c[2]),
                std::max(1, static_cast<int>(2 * s)));
  }
  return out;
}

void write_parse_png(const std::string& path, const cv::Mat& frame, const FaceParse& parse) {
  bool ok = false;
  try {
    ok = cv::imwrite(path, draw_parse(frame, parse));
  } catch (const cv::Exception& e) {
    throw Error("parse", path + ": " + e.what());
  }
  if (!ok) throw Error("parse", path + ": cannot be written");
}

double part_fraction(const FaceParse& parse, const cv::Mat& region, const std::vector<FacePart>& parts) {
  if (region.size() != parse.labels.size() || region.type() != CV_8U)
    throw Error("parse", "the region is not CV_8U of the labels' size");
  bool want[kFacePartCount] = {};
  for (FacePart p : parts) want[static_cast<int>(p)] = true;
  int64_t n = 0, hit = 0;
  for (int y = 0; y < region.rows; ++y) {
    const uint8_t* r = region.ptr<uint8_t>(y);
    const uint8_t* l = parse.labels.ptr<uint8_t>(y);
    for (int x = 0; x < region.cols; ++x)
      if (r[x]) ++n, hit += want[l[x] < kFacePartCount ? l[x] : 0];
  }
  return n ? static_cast<double>(hit) / static_cast<double>(n) : 0.0;
}

}  // namespace facebooth
