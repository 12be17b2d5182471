// Helpers shared by the tests/identity executables.
#pragma once

#include <catch2/catch.hpp>

#include <unistd.h>

#include <array>
#include <filesystem>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "pipeline/identity/identity.h"
#include "pipeline/landmarks/landmarks.h"

namespace fbtest {

// What scripts/setup fetched; without it the tests must fail, loudly.
inline std::string require_cache(const std::string& rel) {
  const std::string p = std::string(FACEBOOTH_CACHE_DIR) + "/" + rel;
  if (!std::filesystem::exists(p)) FAIL(p << " is missing: run scripts/setup (scripts/fetch-data fills .cache/)");
  return p;
}

inline std::string face_api_dir() {
  require_cache("face-api/face_recognition_model-weights_manifest.json");
  return std::string(FACEBOOTH_CACHE_DIR) + "/face-api";
}

// A private folder under the system temp dir, removed when the process ends.
inline const std::filesystem::path& scratch_dir() {
  struct Dir {
    std::filesystem::path p;
    Dir() : p(std::filesystem::temp_directory_path() / ("fb_identity_test_" + std::to_string(::getpid()))) {
      std::filesystem::create_directories(p);
    }
    ~Dir() {
      std::error_code ec;
      std::filesystem::remove_all(p, ec);
    }
  };
  static Dir d;
  return d.p;
}

// The converter's output from the fetched TF.js weights: made once per process
// (~2 s), independent of whether scripts/setup has installed one.
inline const std::string& converted_net_path() {
  static const std::string path = [] {
    const std::string out = (scratch_dir() / "face_descriptor.dat").string();
    facebooth::convert_tfjs_face_descriptor(face_api_dir(), out);
    return out;
  }();
  return path;
}

inline const facebooth::FaceDescriptorNet& descriptor_net() {
  static const facebooth::FaceDescriptorNet net(converted_net_path());
  return net;
}

inline facebooth::LandmarkDetector& landmark_detector() {
  static facebooth::LandmarkDetector d(FACEBOOTH_DLIB_LANDMARKS);  // ~1 s to load: once per process
  return d;
}

// The 68 points of the largest face (HOG at the first upsample 0..2 that finds
// one: messi5's face is ~70 px); FAILs when there is none.
inline std::array<cv::Point2f, 68> landmarks_of(const cv::Mat& bgr, const std::string& what) {
  auto& det = landmark_detector();
  std::vector<cv::Rect2f> faces;
  for (int up = 0; up <= 2 && faces.empty(); ++up) faces = det.detect_faces(bgr, up);
  if (faces.empty()) FAIL("no face found in " << what);
  return det.fit(bgr, faces.front()).pt;
}

inline cv::Mat read_photo(const std::string& name) {
  const std::string p = require_cache("photos/" + name);
  cv::Mat img = cv::imread(p, cv::IMREAD_COLOR);
  if (img.empty()) FAIL(p << ": not readable");
  return img;
}

inline double max_abs_diff(const facebooth::FaceDescriptor& a, const facebooth::FaceDescriptor& b) {
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(double(a[i]) - b[i]));
  return m;
}

}  // namespace fbtest
