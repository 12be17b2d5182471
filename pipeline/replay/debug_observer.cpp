// Debug observer (stages.h): the PNGs `--debug DIR` asks for, drawn from what
// the stages made.
#include <algorithm>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/replay/stages.h"

namespace facebooth {

namespace fs = std::filesystem;

ReplayDebug::ReplayDebug(std::string dir, std::vector<int> frames, size_t frame_count)
    : dir_(std::move(dir)), frames_(std::move(frames)), every_(std::max<size_t>(1, frame_count / 6)) {
  if (dir_.empty()) return;
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) throw Error(dir_, "cannot create the debug folder (" + ec.message() + ")");
}

bool ReplayDebug::drawn(size_t k) const {
  return !dir_.empty() && (frames_.empty() ? k % every_ == 0
                                           : std::find(frames_.begin(), frames_.end(), static_cast<int>(k)) != frames_.end());
}

void ReplayDebug::write(const std::string& name, const cv::Mat& image) const {
  std::vector<uchar> buf;
  cv::imencode(".png", image, buf);
  write_file_atomically((fs::path(dir_) / name).string(), std::string(buf.begin(), buf.end()));
}

void ReplayDebug::retime(const RetimedPairs& pairs) const {
  if (!dir_.empty()) write("retime.png", retime_plot(pairs.source_lip, pairs.target_lip, pairs.retime));
}

void ReplayDebug::composite(const FrameView& c, const Topology& topo, const std::vector<uint8_t>& skin) const {
  const std::string n = std::to_string(c.k);
  const AlignedFrame& a = *c.aligned;
  {  // the seam, and the vertices held as occluded (magenta): the source's hair or hands there
    cv::Mat s = draw_seam(*c.target, topo, a.target_xy, *c.active, *c.labels, *c.hard);
    if (c.occluded)
      for (size_t v = 0; v < c.occluded->size(); ++v)
        if ((*c.occluded)[v])
          cv::circle(s, cv::Point2f(a.target_xy(0, static_cast<Eigen::Index>(v)), a.target_xy(1, static_cast<Eigen::Index>(v))),
                     2, cv::Scalar(255, 0, 255), cv::FILLED, cv::LINE_AA);
    // The mask's vertices that take no part this frame (hidden, or not valid
    // in both frames): always the target's (cyan rings).
    for (size_t v = 0; v < c.mask->size(); ++v)
      if ((*c.mask)[v] && !(*c.active)[v])
        cv::circle(s, cv::Point2f(a.target_xy(0, static_cast<Eigen::Index>(v)), a.target_xy(1, static_cast<Eigen::Index>(v))),
                   3, cv::Scalar(255, 255, 0), 1, cv::LINE_AA);
    write("seam_" + n + ".png", s);
  }
  write("aligned_" + n + ".png", preview_frame(*c.target, a, topo, *c.mask, true));
  write("pasted_" + n + ".png", preview_frame(*c.target, a, topo, *c.mask, false));
  {  // the same seam over the source frame (its vertices where the texture was read), with its landmarks
    cv::Mat s = draw_seam(*c.source, topo, a.source_xy, *c.active, *c.labels, *c.hard);
    for (const cv::Point2f& p : *c.source_landmarks) cv::circle(s, p, 2, cv::Scalar(255, 255, 0), cv::FILLED, cv::LINE_AA);
    write("seam_source_" + n + ".png", s);
  }
  write("membrane_" + n + ".png", draw_membrane(*c.output));
  {  // where the aligned source is valid (white), what the composite used of
     // it (green), the composite's pixels the source could not give (red)
    cv::Mat v;
    cv::cvtColor(c.input->valid, v, cv::COLOR_GRAY2BGR);
    v.setTo(cv::Scalar(0, 200, 0), c.output->region & c.input->valid);
    v.setTo(cv::Scalar(0, 0, 230), c.output->region & ~c.input->valid);
    write("valid_" + n + ".png", v);
  }
  if (c.gain) write("colour_" + n + ".png", draw_gain(*c.target, topo, a.target_xy, *c.gain, skin));
  if (c.source_parse) write("parse_source_" + n + ".png", draw_parse(a.image, *c.source_parse));
  if (c.target_parse) write("parse_target_" + n + ".png", draw_parse(*c.target, *c.target_parse));
  write("result_" + n + ".png", c.output->image);
}

}  // namespace facebooth
