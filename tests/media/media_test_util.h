// Helpers for the media tests: a scratch folder, running ffmpeg/ffprobe (the
// independent reference the tests measure fb_media against), and synthetic
// frames with enough structure (gradients, edges, motion) that an encoder
// has real work to do.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

namespace media_test {

namespace fs = std::filesystem;

// A fresh folder per test, removed afterwards; pid-qualified because CTest
// runs test cases as parallel processes.
class TempDir {
 public:
  TempDir() {
    static std::atomic<int> n{0};
    path_ = fs::temp_directory_path() / ("fb_media_" + std::to_string(::getpid()) + "_" + std::to_string(n++));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

inline std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

struct RunResult {
  int status = -1;
  std::string out;
};

// Runs a shell command, returns its exit status and stdout.
inline RunResult run(const std::string& cmd) {
  RunResult r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

inline std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s;
}

// One ffprobe value, e.g. ffprobe_entry(f, "v:0", "stream=pix_fmt").
inline std::string ffprobe_entry(const std::string& file, const std::string& stream, const std::string& entry,
                                 bool count_packets = false) {
  return trim(run("ffprobe -v error -select_streams " + stream + (count_packets ? " -count_packets" : "") +
                  " -show_entries " + entry + " -of default=noprint_wrappers=1:nokey=1 " + quote(file) +
                  " 2>/dev/null")
                  .out);
}

// ffprobe's frame count: packets actually demuxed (exact for every container).
inline long long ffprobe_frame_count(const std::string& file) {
  const std::string s = ffprobe_entry(file, "v:0", "stream=nb_read_packets", true);
  return s.empty() ? -1 : std::stoll(s);
}

// Generates a file with ffmpeg; true on success.
inline bool ffmpeg(const std::string& args) {
  return run("ffmpeg -nostdin -hide_banner -loglevel error -y " + args + " </dev/null >/dev/null 2>&1").status == 0;
}

// Frame i of a synthetic clip: a diagonal colour gradient that drifts, a
// moving filled circle, a rotating rectangle outline and a checkerboard
// patch -- smooth areas, hard edges and motion.
inline cv::Mat synthetic_frame(int i, int w, int h) {
  cv::Mat img(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y) {
    auto* row = img.ptr<cv::Vec3b>(y);
    for (int x = 0; x < w; ++x) {
      row[x] = cv::Vec3b(static_cast<uchar>((x + 2 * i) * 255 / (w + 200)), static_cast<uchar>(y * 255 / h),
                         static_cast<uchar>(((x + y) / 2 + 3 * i) % 256));
    }
  }
  const double t = i * 0.1;
  cv::circle(img, cv::Point(static_cast<int>(w / 2 + w / 3 * std::cos(t)), static_cast<int>(h / 2 + h / 3 * std::sin(t))),
             h / 8, cv::Scalar(30, 200, 240), cv::FILLED, cv::LINE_AA);
  const cv::RotatedRect rr(cv::Point2f(w * 0.3f, h * 0.6f), cv::Size2f(w * 0.25f, h * 0.15f), static_cast<float>(i * 4));
  cv::Point2f pts[4];
  rr.points(pts);
  for (int k = 0; k < 4; ++k) cv::line(img, pts[k], pts[(k + 1) % 4], cv::Scalar(250, 250, 250), 3, cv::LINE_AA);
  for (int y = 0; y < h / 6; ++y)
    for (int x = 0; x < w / 6; ++x)
      if (((x / 8) + (y / 8) + i / 10) % 2) img.at<cv::Vec3b>(h - 1 - y, w - 1 - x) = cv::Vec3b(20, 20, 20);
  return img;
}

}  // namespace media_test
