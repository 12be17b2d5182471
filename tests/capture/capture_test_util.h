// Helpers for the capture tests: generated sources in a private temp folder,
// and a stopwatch on the clock the cameras use.
#pragma once

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/camera.h"

namespace facebooth::test {

// A folder removed when the test ends, unique per process and test.
class TempDir {
 public:
  TempDir() {
    static std::atomic<int> n{0};
    path_ = std::filesystem::temp_directory_path() /
            ("fb_capture_" + std::to_string(::getpid()) + "_" + std::to_string(n++));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::string str() const { return path_.string(); }

 private:
  std::filesystem::path path_;
};

// Frame k of a generated source is a flat grey of level(k): the content of a
// delivered frame says which source frame it was.
inline int level(int64_t k) { return static_cast<int>((k * 10) % 250); }

inline cv::Mat make_image(int64_t k, cv::Size size = {64, 48}) {
  return cv::Mat(size, CV_8UC3, cv::Scalar::all(level(k)));
}

// n PNGs "frame_000.png"... in `dir` (zero-padded: the fake sorts by name).
inline void write_image_folder(const std::filesystem::path& dir, int n, cv::Size size = {64, 48}) {
  std::filesystem::create_directories(dir);
  for (int k = 0; k < n; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%03d.png", k);
    cv::imwrite((dir / name).string(), make_image(k, size));
  }
}

inline int pixel(const Frame& f) { return f.image.at<cv::Vec3b>(0, 0)[0]; }

inline double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

using std::chrono_literals::operator""ms;
using std::chrono_literals::operator""s;

}  // namespace facebooth::test
