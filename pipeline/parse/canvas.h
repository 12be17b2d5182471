// The face-attached canvas every parse step works on (parse.h), and the
// zones of the face on it. Internal to pipeline/parse.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/parse/parse.h"

namespace facebooth::parse_detail {

// Canonical face coordinates: eye centres at (∓0.5, 0), unit = IOD, v down.
inline constexpr double kU0 = -2.0, kU1 = 2.0, kV0 = -2.3, kV1 = 2.6;

struct Canvas {
  double ppi = 0;                 // canvas pixels per IOD
  double iod_px = 0;              // IOD in the frame
  cv::Size size;                  // canvas size
  cv::Matx23d to_canvas;          // frame pixel → canvas pixel
  cv::Mat bgr, lab;               // CV_8UC3 canvas-sized
  cv::Mat in_frame;               // CV_8U 255 where the canvas pixel lies inside the frame
  cv::Mat face;                   // CV_8U 255 = the face region (visible mesh triangles or landmark polygon)
  cv::Mat eyes, lips, mouth;      // CV_8U feature polygons
  cv::Mat brow_band;              // CV_8U band along the brows
  std::array<cv::Point2f, 68> lm{};  // landmarks on the canvas
  std::vector<cv::Point2f> vertices;  // mesh vertices on the canvas (empty without a mesh)
  std::vector<uint8_t> visible;

  // Canvas pixel of canonical (u, v), and back.
  cv::Point2f px(double u, double v) const {
    return {static_cast<float>((u - kU0) * ppi), static_cast<float>((v - kV0) * ppi)};
  }
  double u_of(double x) const { return x / ppi + kU0; }
  double v_of(double y) const { return y / ppi + kV0; }
  cv::Point2f canonical(const cv::Point2f& p) const {
    return {static_cast<float>(u_of(p.x)), static_cast<float>(v_of(p.y))};
  }
  int len(double iod) const { return std::max(1, static_cast<int>(std::lround(iod * ppi))); }  // IOD → pixels
};

// Resamples the face's neighbourhood onto the canvas and draws its zones.
// Throws Error "parse: …" for bad inputs.
Canvas make_canvas(const FaceInput& face, const Topology* topology, const ParseOptions& options);

// A canonical rectangle u ∈ [u0, u1], v ∈ [v0, v1] as a canvas mask (CV_8U 255).
cv::Mat rect_mask(const Canvas& c, double u0, double u1, double v0, double v1);

// The brows' inner four fifths: canvas columns from landmark 18 to 21 and
// 22 to 25 (CV_8U 255). Past them a brow's outer end meets the temple's hair.
cv::Mat brow_core(const Canvas& c);

// The ridge (thin line) response of the canvas' lightness: black-hat plus
// half the top-hat with a 0.08 IOD ellipse (CV_32F, lightness levels).
cv::Mat ridge_map(const Canvas& c);

// The glasses zone: around both eyes, the nose bridge and the temples, less the eyes.
cv::Mat glasses_zone(const Canvas& c);

// Columns' max of `ridge` over v ∈ [v0, v1], averaged over u ∈ [u0, u1] ∪ [−u1, −u0] (u0 ≥ 0).
double column_max_mean(const Canvas& c, const cv::Mat& ridge, double u0, double u1, double v0, double v1);

// The score of a pair of lines across the nose bridge and under the eyes, over the cheeks' (parse.h).
double glasses_score(const Canvas& c, const cv::Mat& ridge);

}  // namespace facebooth::parse_detail
