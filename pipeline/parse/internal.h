// Colour-model pieces shared by the model builder and the per-frame parse.
// Internal to pipeline/parse.
#pragma once

#include <algorithm>
#include <array>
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
// The skin's log density of an 8-bit Lab colour: its own (ls = m.skin(lab)),
// or, within reason of the skin's lightness, its chroma at another
// lightness (m.skin_shaded: shadows, highlights), whichever is higher.
inline float skin_score(const ParseModel& m, const cv::Vec3b& lab, float ls) {
  const float lmed = m.skin.median[0];
  if (m.skin_shaded.empty() || lab[0] < 0.4f * lmed || lab[0] > lmed + 60) return ls;
  return std::max(ls, m.skin_shaded(lab) + m.skin.typical - m.skin_shaded.typical - 1.0f);
}
// Per-pixel classes of a canvas (parse_frame.cpp); `previous`: the last
// frame's labels (empty: none), which gain `stickiness`.
void classify(const Canvas& c, const ParseModel& m, const cv::Mat& previous, float stickiness, cv::Mat& labels,
              cv::Mat& unexplained);
// Per brow (0: landmarks 17–21, 1: 22–26), the share of the canvas pixels
// labelled Hair over the forehead just above it (0.03–0.25 IOD above the
// brow band, over the brow's inner four fifths).
std::array<double, 2> hair_above_brows(const Canvas& c, const cv::Mat& labels);
// The side of a canvas column: 0 towards landmarks 17–21, 1 towards 22–26.
inline int brow_side(const Canvas& c, int x) { return x < 0.5f * (c.lm[21].x + c.lm[22].x) ? 0 : 1; }

}  // namespace facebooth::parse_detail
