// Colour-model pieces shared by the model builder and the per-frame parse.
// Internal to pipeline/parse.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/parse/canvas.h"
#include "pipeline/parse/parse.h"

namespace facebooth::parse_detail {

// A histogram of 8-bit Lab samples smoothed by [1 2 1] passes along L and
// along a and b, as log densities, with its floor, typical value and median.
ColourModel make_colour_model(const std::vector<cv::Vec3b>& samples, int l_passes, int ab_passes);
// The samples within a robust distance of their median.
std::vector<cv::Vec3b> trim(const std::vector<cv::Vec3b>& samples);
// The canvas' Lab pixels under `mask` that lie inside the frame, appended.
void collect(const Canvas& c, const cv::Mat& mask, std::vector<cv::Vec3b>& out);

}  // namespace facebooth::parse_detail
