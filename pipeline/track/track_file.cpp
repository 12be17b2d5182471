// Track value methods, the track file, key-frame files and the overlay picture.
#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/track/track.h"

namespace facebooth {

using nlohmann::json;

Weights Track::weights(size_t t) const {
  const FaceState& s = frames.at(t);
  return Weights{identity, s.expr, s.vis};
}

Eigen::VectorXf Track::face(const FaceModel& model, size_t t) const {
  Eigen::VectorXf f = model.face(weights(t));
  if (identity_offsets.cols() == model.vertex_count())
    f += Eigen::Map<const Eigen::VectorXf>(identity_offsets.data(), identity_offsets.size());
  return f;
}

Eigen::VectorXf Track::neutral_face(const FaceModel& model) const {
  Eigen::VectorXf f = model.face(Weights{identity, model.mean_weights(Attribute::Expression),
                                         model.mean_weights(Attribute::Viseme)});
  if (identity_offsets.cols() == model.vertex_count())
    f += Eigen::Map<const Eigen::VectorXf>(identity_offsets.data(), identity_offsets.size());
  return f;
}

Eigen::Matrix2Xf Track::vertices_2d(const FaceModel& model, size_t t) const {
  const Eigen::VectorXf f = face(model, t);
  const FaceState& s = frames.at(t);
  const Eigen::Matrix<double, 2, 3> sPR = s.pose.s * s.pose.R.topRows<2>();
  const Eigen::Map<const Eigen::Matrix3Xf> X(f.data(), 3, f.size() / 3);
  return ((sPR * X.cast<double>()).colwise() + s.pose.t).cast<float>();
}

size_t Track::tracked_count() const {
  size_t n = 0;
  for (const FaceState& s : frames) n += s.tracked;
  return n;
}

double Track::mean_confidence() const {
  double sum = 0;
  size_t n = 0;
  for (const FaceState& s : frames)
    if (s.tracked) sum += s.confidence, ++n;
  return n ? sum / static_cast<double>(n) : 0.0;
}

double Track::mean_landmark_error_iod() const {
  double sum = 0;
  size_t n = 0;
  for (const FaceState& s : frames)
    if (s.tracked && !s.keyframe && s.landmark_error_iod > 0) sum += s.landmark_error_iod, ++n;
  return n ? sum / static_cast<double>(n) : 0.0;
}

namespace {
json vec(const Eigen::VectorXf& v) { return std::vector<float>(v.data(), v.data() + v.size()); }

// Numbers of a track or key-frame file. JSON has no NaN, but 1e999 reads as
// infinity and 1e300 overflows a float: both are refused here, as is a
// fraction or an out-of-range value where an integer belongs (a bare
// conversion of those is undefined behaviour).
constexpr double kMaxCoordinate = 1e7;
double finite(const json& v, const std::string& what, const std::string& path, double limit = 1e30) {
  if (!v.is_number()) throw Error(path, what + " is not a number");
  const double x = v.get<double>();
  if (!std::isfinite(x) || std::abs(x) > limit) throw Error(path, what + " is not a finite number in range");
  return x;
}
int64_t integer(const json& v, const std::string& what, int64_t lo, int64_t hi, const std::string& path) {
  if (!v.is_number_integer() || (v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(hi)) ||
      v.get<int64_t>() < lo || v.get<int64_t>() > hi)
    throw Error(path, what + " is " + v.dump().substr(0, 40) + ", not an integer in " + std::to_string(lo) + ".." +
                          std::to_string(hi));
  return v.get<int64_t>();
}
std::vector<float> floats(const json& j, const std::string& what, const std::string& path, double limit = 1e30) {
  if (!j.is_array()) throw Error(path, what + " is not a list of numbers");
  std::vector<float> v;
  v.reserve(j.size());
  for (const json& x : j) v.push_back(static_cast<float>(finite(x, what, path, limit)));
  return v;
}
Eigen::VectorXf to_vec(const json& j, const std::string& what, const std::string& path) {
  const std::vector<float> v = floats(j, what, path);
  return Eigen::Map<const Eigen::VectorXf>(v.data(), static_cast<Eigen::Index>(v.size()));
}
}  // namespace

void Track::save(const std::string& path) const {
  json j;
  j["format"] = "facebooth-track";
  j["version"] = kFileVersion;
  j["model_hash"] = model_hash;
  j["video"] = video;
  j["width"] = width;
  j["height"] = height;
  j["fps"] = fps;
  j["identity"] = vec(identity);
  j["identity_offsets"] = std::vector<float>(identity_offsets.data(), identity_offsets.data() + identity_offsets.size());
  json fr = json::array();
  for (size_t t = 0; t < frames.size(); ++t) {
    const FaceState& s = frames[t];
    json f;
    f["pts_us"] = t < pts_us.size() ? pts_us[t] : 0;
    f["tracked"] = s.tracked;
    if (s.detected) f["detected"] = true;
    if (s.keyframe) f["keyframe"] = true;
    f["confidence"] = s.confidence;
    if (s.tracked) {
      f["s"] = s.pose.s;
      f["R"] = std::vector<double>(s.pose.R.data(), s.pose.R.data() + 9);
      f["t"] = {s.pose.t.x(), s.pose.t.y()};
      f["expr"] = vec(s.expr);
      f["vis"] = vec(s.vis);
      f["landmark_error_iod"] = s.landmark_error_iod;
      std::vector<float> lm;
      for (const cv::Point2f& p : s.landmarks.pt) lm.push_back(p.x), lm.push_back(p.y);
      f["landmarks"] = lm;
    }
    fr.push_back(std::move(f));
  }
  j["frames"] = std::move(fr);
  write_file_atomically(path, j.dump() + "\n");
}

Track Track::load(const std::string& path, const FaceModel* model) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, "cannot open the track file");
  json j;
  try {
    j = json::parse(in);
  } catch (const std::exception& e) {
    throw Error(path, "not a track file (JSON: " + std::string(e.what()) + ")");
  }
  if (!j.is_object() || j.value("format", "") != "facebooth-track") throw Error(path, "not a facebooth track file");
  const int version = j.value("version", 0);
  if (version > kFileVersion)
    throw Error(path, "track file version " + std::to_string(version) + " is newer than this program's " +
                          std::to_string(kFileVersion));
  Track t;
  try {
    t.model_hash = j.at("model_hash").get<std::string>();
    t.video = j.value("video", "");
    t.width = static_cast<int>(integer(j.at("width"), "width", 1, 65536, path));
    t.height = static_cast<int>(integer(j.at("height"), "height", 1, 65536, path));
    t.fps = finite(j.at("fps"), "fps", path, 1000);
    if (t.fps < 0) throw Error(path, "fps is negative");
    t.identity = to_vec(j.at("identity"), "identity", path);
    const Eigen::VectorXf off = to_vec(j.value("identity_offsets", json::array()), "identity offsets", path);
    if (off.size() % 3 != 0) throw Error(path, "identity offsets are not 3-vectors");
    t.identity_offsets = Eigen::Map<const Eigen::Matrix3Xf>(off.data(), 3, off.size() / 3);
    for (const json& f : j.at("frames")) {
      FaceState s;
      const std::string fn = "frame " + std::to_string(t.frames.size());
      t.pts_us.push_back(integer(f.at("pts_us"), fn + ": pts_us", int64_t{-1} << 53, int64_t{1} << 53, path));
      s.tracked = f.at("tracked").get<bool>();
      s.detected = f.value("detected", false);
      s.keyframe = f.value("keyframe", false);
      s.confidence = static_cast<float>(finite(f.at("confidence"), fn + ": confidence", path));
      if (s.tracked) {
        s.pose.s = finite(f.at("s"), fn + ": scale", path, kMaxCoordinate);
        const json& rj = f.at("R");
        if (!rj.is_array() || rj.size() != 9) throw Error(path, "a frame's rotation does not have 9 entries");
        for (int k = 0; k < 9; ++k) s.pose.R.data()[k] = finite(rj[static_cast<size_t>(k)], fn + ": rotation", path, 2);
        if (!f.at("t").is_array() || f.at("t").size() != 2) throw Error(path, fn + ": translation is not [x, y]");
        s.pose.t = {finite(f.at("t")[0], fn + ": translation", path, kMaxCoordinate),
                    finite(f.at("t")[1], fn + ": translation", path, kMaxCoordinate)};
        s.expr = to_vec(f.at("expr"), fn + ": expression weights", path);
        s.vis = to_vec(f.at("vis"), fn + ": viseme weights", path);
        s.landmark_error_iod = f.contains("landmark_error_iod") ? finite(f["landmark_error_iod"], fn + ": landmark error", path) : 0.0;
        const std::vector<float> lm = floats(f.at("landmarks"), fn + ": landmarks", path, kMaxCoordinate);
        if (lm.size() != 2 * kNumLandmarks) throw Error(path, "a frame's landmarks are not 68 points");
        for (int i = 0; i < kNumLandmarks; ++i) s.landmarks.pt[static_cast<size_t>(i)] = {lm[2 * i], lm[2 * i + 1]};
        s.landmarks.box = box_from_landmarks(s.landmarks);
      }
      t.frames.push_back(std::move(s));
    }
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(path, std::string("malformed track file: ") + e.what());
  }
  if (model) {
    if (model->hash() != t.model_hash)
      throw Error(path, "tracked with model " + t.model_hash + ", not with this model (" + model->hash() +
                            "): track it again");
    for (const FaceState& s : t.frames)
      if (s.tracked && (s.expr.size() != model->rank(Attribute::Expression) || s.vis.size() != model->rank(Attribute::Viseme)))
        throw Error(path, "weights do not match the model's ranks");
    if (t.identity.size() != model->rank(Attribute::Identity)) throw Error(path, "identity does not match the model");
    if (t.identity_offsets.cols() != 0 && t.identity_offsets.cols() != model->vertex_count())
      throw Error(path, "identity offsets do not match the model's vertex count");
    for (FaceState& s : t.frames)
      if (!s.tracked) {
        s.expr = model->mean_weights(Attribute::Expression);
        s.vis = model->mean_weights(Attribute::Viseme);
      }
  }
  return t;
}

std::vector<Keyframe> load_keyframes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, "cannot open the key-frame file");
  std::vector<Keyframe> out;
  try {
    const json j = json::parse(in);
    for (const json& k : j.at("keyframes")) {
      Keyframe kf;
      kf.frame = static_cast<int>(integer(k.at("frame"), "key frame: frame", 0, 1 << 30, path));
      const json& lm = k.at("landmarks");
      if (!lm.is_array() || lm.size() != kNumLandmarks)
        throw Error(path, "key frame " + std::to_string(kf.frame) + ": expected 68 [x, y] landmarks, got " +
                              std::to_string(lm.size()));
      for (int i = 0; i < kNumLandmarks; ++i)
        kf.landmarks[static_cast<size_t>(i)] = {
            static_cast<float>(finite(lm.at(i).at(0), "key frame " + std::to_string(kf.frame) + ": landmark", path, kMaxCoordinate)),
            static_cast<float>(finite(lm.at(i).at(1), "key frame " + std::to_string(kf.frame) + ": landmark", path, kMaxCoordinate))};
      out.push_back(kf);
    }
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(path, std::string("not a key-frame file (") + e.what() + ")");
  }
  return out;
}

cv::Mat draw_track_overlay(const cv::Mat& frame, const FaceModel& model, const Track& track, size_t t) {
  cv::Mat out = frame.clone();
  const FaceState& s = track.frames.at(t);
  if (s.tracked) {
    const Eigen::Matrix2Xf xy = track.vertices_2d(model, t);
    const Eigen::VectorXf f = track.face(model, t);
    auto px = [&](int32_t v) { return cv::Point(cvRound(xy(0, v) * 16), cvRound(xy(1, v) * 16)); };
    for (const auto& tri : model.topology().triangles) {
      // Front-facing only: the image-space winding flips for back faces.
      const Eigen::Vector2f a = xy.col(tri[0]), b = xy.col(tri[1]), c = xy.col(tri[2]);
      const float cross = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
      if (cross > 0) continue;
      const cv::Point pts[3] = {px(tri[0]), px(tri[1]), px(tri[2])};
      cv::polylines(out, std::vector<cv::Point>(pts, pts + 3), true, {80, 200, 80}, 1, cv::LINE_AA, 4);
    }
    for (const cv::Point2f& p : s.landmarks.pt) cv::circle(out, p * 16, 2 * 16, {0, 220, 255}, -1, cv::LINE_AA, 4);
    for (int32_t v : model.topology().landmarks) cv::circle(out, px(v), 2 * 16, {40, 40, 255}, -1, cv::LINE_AA, 4);
    (void)f;
  }
  std::ostringstream text;
  text.precision(2);
  text << std::fixed << "frame " << t;
  if (s.tracked) {
    const Eigen::Vector3d e = s.pose.euler_deg();
    text << "  conf " << s.confidence << "  yaw " << e.x() << " pitch " << e.y() << " roll " << e.z();
  } else {
    text << "  NO FACE";
  }
  if (s.keyframe) text << "  KEY";
  cv::putText(out, text.str(), {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 0, 0}, 3, cv::LINE_AA);
  cv::putText(out, text.str(), {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1, cv::LINE_AA);
  return out;
}

}  // namespace facebooth
