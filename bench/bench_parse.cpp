// Cost and look of the face parse (pipeline/parse) on a clip or a photo:
// tracks the clip (or finds the photo's landmarks), builds the clip's parse
// model from --model-frames frames spread over it, parses every frame in
// order with one FaceParser, and writes the debug PNG of the named frames.
// One JSON line: {"bench":"parse","metric":"ms_per_frame","value":…,"unit":"ms","clip":…,
//   "frame_size":[w,h],"pixels_per_iod":…,"model_ms":…,"glasses":…,"hair":…,"facial_hair":…}
//   bench_parse CLIP_OR_PHOTO [--frames 0,25,…] [--out DIR] [--ppi N] [--model-frames N] [--scale-to W]
// --scale-to resizes the frames to width W first (e.g. 640, the live preview's size).
// --track FILE reuses (or writes, when it does not exist) the clip's track.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/parse/parse.h"
#include "pipeline/track/track.h"

using namespace facebooth;
using Clock = std::chrono::steady_clock;

namespace {

double ms(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

struct Clip {
  std::vector<cv::Mat> images;
  std::vector<FaceInput> faces;  // image empty = no face
};

FaceInput input_of(const cv::Mat& image, const FaceModel& model, const Track& track, size_t t, double scale) {
  FaceInput f;
  f.image = image;
  if (!track.frames[t].tracked) return f;
  f.xy = track.vertices_2d(model, t) * static_cast<float>(scale);
  std::array<cv::Point2f, 68> lm{};
  for (size_t i = 0; i < 68; ++i) lm[i] = track.frames[t].landmarks.pt[i] * static_cast<float>(scale);
  f.landmarks = lm;
  return f;
}

Clip load(const std::string& path, const FaceModel& model, const std::string& track_file, int scale_to) {
  Clip c;
  const std::string ext = std::filesystem::path(path).extension();
  if (ext == ".jpg" || ext == ".png" || ext == ".jpeg") {
    cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
    if (img.empty()) throw Error(path, "not an image");
    LandmarkDetector det;
    const auto boxes = det.detect_faces(img, img.cols < 400 ? 1 : 0);
    if (boxes.empty()) throw Error(path, "no face found");
    const Landmarks68 lm = det.fit(img, boxes[0]);
    double s = 1;
    if (scale_to > 0) s = static_cast<double>(scale_to) / img.cols, cv::resize(img, img, {}, s, s, cv::INTER_AREA);
    FaceInput f;
    f.image = img;
    std::array<cv::Point2f, 68> pts{};
    for (size_t i = 0; i < 68; ++i) pts[i] = lm.pt[i] * static_cast<float>(s);
    f.landmarks = pts;
    c.images.push_back(img);
    c.faces.push_back(f);
    return c;
  }
  std::vector<Frame> frames;
  Track track;
  if (!track_file.empty() && std::filesystem::exists(track_file)) {
    track = Track::load(track_file, &model);
    VideoReader r(path);
    for (Frame f; r.read(f);) frames.push_back(f);
  } else {
    LandmarkDetector det;
    track = track_video(path, model, det, {}, {}, nullptr, &frames);
    if (!track_file.empty()) track.save(track_file);
  }
  for (size_t t = 0; t < frames.size() && t < track.frames.size(); ++t) {
    cv::Mat img = frames[t].image;
    double s = 1;
    if (scale_to > 0) s = static_cast<double>(scale_to) / img.cols, cv::resize(img, img, {}, s, s, cv::INTER_AREA);
    c.images.push_back(img);
    c.faces.push_back(input_of(img, model, track, t, s));
  }
  return c;
}

std::vector<int> ints(const std::string& s) {
  std::vector<int> out;
  std::stringstream in(s);
  for (std::string x; std::getline(in, x, ',');)
    if (!x.empty()) out.push_back(std::stoi(x));
  return out;
}

}  // namespace

int main(int argc, char** argv) try {
  if (argc < 2) throw Error("bench_parse", "usage: bench_parse CLIP_OR_PHOTO [--frames a,b] [--out DIR] [--ppi N] [--model-frames N] [--scale-to W] [--track FILE]");
  const std::string path = argv[1];
  std::vector<int> named;
  std::string out_dir, track_file;
  ParseOptions opt;
  int model_frames = 8, scale_to = 0;
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--frames") named = ints(v);
    else if (a == "--out") out_dir = v;
    else if (a == "--ppi") opt.pixels_per_iod = std::stod(v);
    else if (a == "--model-frames") model_frames = std::stoi(v);
    else if (a == "--scale-to") scale_to = std::stoi(v);
    else if (a == "--track") track_file = v;
    else throw Error("bench_parse", "unknown option " + a);
  }
  const FaceModel model = FaceModel::load(FaceModel::default_path());
  const Clip clip = load(path, model, track_file, scale_to);
  std::vector<FaceInput> seeds;
  std::vector<size_t> with_face;
  for (size_t t = 0; t < clip.faces.size(); ++t)
    if (clip.faces[t].landmarks) with_face.push_back(t);
  if (with_face.empty()) throw Error(path, "no tracked frame");
  const size_t n = std::min(with_face.size(), static_cast<size_t>(std::max(1, model_frames)));
  for (size_t i = 0; i < n; ++i) seeds.push_back(clip.faces[with_face[i * with_face.size() / n]]);
  const auto t0 = Clock::now();
  const ParseModel pm = build_parse_model(seeds, &model.topology(), opt);
  const double model_ms = ms(t0);
  FaceParser parser(pm, &model.topology(), opt);
  if (!out_dir.empty()) {
    std::filesystem::create_directories(out_dir);
    cv::Mat r;
    pm.glasses_ridge.convertTo(r, CV_8U, 4.0);
    cv::imwrite(out_dir + "/glasses_ridge.png", r);
  }
  double total = 0;
  int parsed = 0;
  const std::set<int> want(named.begin(), named.end());
  if (!out_dir.empty()) std::filesystem::create_directories(out_dir);
  for (size_t t = 0; t < clip.faces.size(); ++t) {
    const auto t1 = Clock::now();
    const FaceParse p = clip.faces[t].landmarks ? parser.parse(clip.faces[t]) : parser.no_face(clip.images[t].size());
    if (clip.faces[t].landmarks) total += ms(t1), ++parsed;
    if (!out_dir.empty() && want.count(static_cast<int>(t))) {
      write_parse_png(out_dir + "/parse_" + std::to_string(t) + ".png", clip.images[t], p);
      cv::imwrite(out_dir + "/frame_" + std::to_string(t) + ".png", clip.images[t]);
    }
  }
  nlohmann::json j = {{"bench", "parse"},
                      {"metric", "ms_per_frame"},
                      {"value", parsed ? total / parsed : 0},
                      {"unit", "ms"},
                      {"clip", std::filesystem::path(path).filename().string()},
                      {"frame_size", {clip.images[0].cols, clip.images[0].rows}},
                      {"frames", parsed},
                      {"pixels_per_iod", opt.pixels_per_iod},
                      {"model_ms", model_ms},
                      {"glasses", pm.glasses},
                      {"glasses_score", pm.glasses_score},
                      {"hair", !pm.hair.empty()},
                      {"facial_hair", !pm.facial_hair.empty()},
                      {"brows", !pm.brows.empty()},
                      {"background", !pm.background.empty()}};
  std::printf("%s\n", j.dump().c_str());
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_parse: %s\n", e.what());
  return 1;
}
