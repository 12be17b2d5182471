// facebooth identity, internal (tests and tools; no dlib): the two halves of
// FaceDescriptorNet::describe(), so the network can be checked on exactly the
// pixels it sees.
// - face_chip_rgb: the 150x150 chip describe() cuts (dlib's get_face_chip_details,
//   0.25 padding, + extract_image_chip), CV_8UC3 in R,G,B byte order.
// - dlib_face_chip_rgb: dlib's own chip from the landmarks rounded to whole
//   pixels (what dlib's examples do): the twin face_chip_rgb's sub-pixel fit
//   is tested against (equal on whole-pixel landmarks).
// - describe_chips: the network's outputs for already-cut 150x150 RGB chips
//   (one batched forward pass), through a net loaded from `dat_path`.
// - kTfjsManifest: the manifest name the converter reads.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/identity/identity.h"

namespace facebooth::identity_internal {

inline constexpr const char* kTfjsManifest = "face_recognition_model-weights_manifest.json";
inline constexpr int kChipSize = 150;

cv::Mat face_chip_rgb(const cv::Mat& bgr, const std::array<cv::Point2f, 68>& landmarks);
cv::Mat dlib_face_chip_rgb(const cv::Mat& bgr, const std::array<cv::Point2f, 68>& landmarks);
std::vector<FaceDescriptor> describe_chips(const std::string& dat_path, const std::vector<cv::Mat>& rgb_chips);

}  // namespace facebooth::identity_internal
