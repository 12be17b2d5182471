// facebooth common: a video frame as it travels between stages.
//
// Contract: `image` is 8-bit BGR (CV_8UC3), owned (not a view into a decoder
// buffer). `pts_us` is the presentation time in microseconds from the start of
// the stream (for a camera: from start()). `index` is the frame's sequence
// number from 0: for a file, frames decoded; for a camera, the capture
// sequence (as V4L2's and libcamera's), so a gap means frames were lost. Plain value: cheap to move, copying shares the pixels (cv::Mat).
#pragma once

#include <cstdint>

#include <opencv2/core.hpp>

namespace facebooth {

struct Frame {
  cv::Mat image;
  int64_t pts_us = 0;
  int64_t index = 0;
};

}  // namespace facebooth
