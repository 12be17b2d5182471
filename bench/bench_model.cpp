// Benchmark of the face model (§4): build time, Eq. 1, and the per-attribute
// 2D fit on 68 markers. One JSON object per line.
//   bench_model [MODEL_FILE]   (default: the installed default model)
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "pipeline/common/error.h"
#include "pipeline/model/model.h"

using namespace facebooth;
using Clock = std::chrono::steady_clock;

namespace {
void emit(const std::string& metric, double value, const std::string& unit, const FaceModel& m, int iterations) {
  nlohmann::json j = {{"bench", "model"},       {"metric", metric},
                      {"value", value},         {"unit", unit},
                      {"vertices", m.vertex_count()},
                      {"ranks", {m.rank(Attribute::Identity), m.rank(Attribute::Expression), m.rank(Attribute::Viseme)}},
                      {"iterations", iterations}, {"threads", 1}};
  std::printf("%s\n", j.dump().c_str());
}
template <typename F>
double time_us(int n, F&& f) {
  const auto t0 = Clock::now();
  for (int i = 0; i < n; ++i) f();
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / n;
}
}  // namespace

int main(int argc, char** argv) try {
  const FaceModel m = FaceModel::load(argc > 1 ? argv[1] : FaceModel::default_path());
  const std::vector<int32_t> verts(m.topology().landmarks.begin(), m.topology().landmarks.end());
  const Weights w = m.named_weights("mean", "smile", "aa");
  const Pose pose = Pose::frontal(6, {320, 240});
  const Eigen::Matrix2Xd markers = project(pose, m.face(w), verts);
  volatile float sink = 0;
  const int n1 = 200;
  emit("face_eq1", time_us(n1, [&] { sink = sink + m.face(w)(0); }), "us", m, n1);
  const int n2 = 2000;
  for (Attribute a : {Attribute::Identity, Attribute::Expression, Attribute::Viseme}) {
    const double us = time_us(n2, [&] { sink = sink + fit_attribute_2d(m, a, w, pose, verts, markers)(0); });
    emit(std::string("fit_2d_68_markers_") + attribute_name(a), us, "us", m, n2);
  }
  const int n3 = 200;
  emit("fit_pose_68", time_us(n3, [&] {
         const Eigen::VectorXf f = m.face(w, verts);
         sink = sink + static_cast<float>(fit_pose(Eigen::Map<const Eigen::Matrix3Xf>(f.data(), 3, 68).cast<double>(), markers).s);
       }), "us", m, n3);
  return 0;
} catch (const Error& e) {
  std::fprintf(stderr, "bench_model: %s\n", e.what());
  return 1;
}
