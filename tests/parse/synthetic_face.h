// A drawn face whose parts are known: the default model's mean face projected
// frontally, skin on its triangles, hair over the head, brows, eyes, lips;
// optionally a fringe of hair across the left forehead, thin glasses and
// brows raised above their landmarks.
// For the parse tests and the parse figures of the quality tests.
#pragma once

#include <opencv2/core.hpp>

#include "pipeline/model/model.h"
#include "pipeline/parse/parse.h"

namespace facebooth::test {

struct SyntheticFace {
  cv::Mat image;              // 480 × 480 BGR
  FaceInput input;            // image, landmarks and mesh
  cv::Mat fringe;             // CV_8U: the fringe's pixels (empty without one)
  cv::Mat clean_skin;         // CV_8U: forehead right of the fringe and both cheeks, nothing drawn on them
  cv::Mat rims;               // CV_8U: the glasses' rims (empty without them)
  cv::Mat brows;              // CV_8U: the brows as drawn
  double iod = 0;             // px
};

struct SyntheticOptions {
  bool fringe = false;
  bool glasses = false;
  cv::Point2f shift{0, 0};            // moves the whole face (px)
  double brow_lift = 0;               // brows drawn this far (IOD) above their landmarks: raised past where the points follow
  cv::Scalar skin{125, 150, 205};     // BGR
  cv::Scalar hair{150, 150, 150};
  uint64_t seed = 1;
};

const FaceModel& synthetic_model();  // FaceModel::default_path(), loaded once
SyntheticFace synthetic_face(const SyntheticOptions& o);

}  // namespace facebooth::test
