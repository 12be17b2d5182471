// A shaded orthographic picture of a model face (painter's algorithm, Lambert).
#include <algorithm>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "pipeline/model/model.h"

namespace facebooth {

cv::Mat render_face(const FaceModel& model, const Weights& w, int size, double yaw_deg, double pitch_deg,
                    bool annotations) {
  const Eigen::VectorXf f = model.face(w);
  const int n = model.vertex_count();
  const Eigen::Matrix3d turn = (Eigen::AngleAxisd(pitch_deg * M_PI / 180, Eigen::Vector3d::UnitX()) *
                                Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitY()))
                                   .toRotationMatrix();
  Eigen::Matrix3Xd P(3, n);
  for (int i = 0; i < n; ++i) P.col(i) = turn * f.segment<3>(3 * i).cast<double>();
  const Eigen::Vector3d lo = P.rowwise().minCoeff(), hi = P.rowwise().maxCoeff();
  const double scale = 0.9 * size / std::max(hi.x() - lo.x(), hi.y() - lo.y());
  const Eigen::Vector2d c = 0.5 * (lo.head<2>() + hi.head<2>());
  auto img_pt = [&](int v) {
    return cv::Point2f(static_cast<float>(size / 2.0 + scale * (P(0, v) - c.x())),
                       static_cast<float>(size / 2.0 - scale * (P(1, v) - c.y())));
  };
  cv::Mat img(size, size, CV_8UC3, cv::Scalar(40, 40, 40));
  const auto& tris = model.topology().triangles;
  std::vector<size_t> order(tris.size());
  std::iota(order.begin(), order.end(), 0);
  auto depth = [&](size_t t) { return P(2, tris[t][0]) + P(2, tris[t][1]) + P(2, tris[t][2]); };
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return depth(a) < depth(b); });  // far first
  const Eigen::Vector3d light = Eigen::Vector3d(0.3, 0.4, 1.0).normalized();
  for (size_t t : order) {
    const auto& tri = tris[t];
    const Eigen::Vector3d nrm = (P.col(tri[1]) - P.col(tri[0])).cross(P.col(tri[2]) - P.col(tri[0]));
    if (nrm.z() <= 0) continue;  // back-facing
    const double shade = std::max(0.15, nrm.normalized().dot(light));
    const cv::Point pts[3] = {img_pt(tri[0]), img_pt(tri[1]), img_pt(tri[2])};
    cv::fillConvexPoly(img, pts, 3, cv::Scalar(150 * shade + 30, 180 * shade + 30, 215 * shade + 30), cv::LINE_AA);
  }
  if (annotations) {
    const auto& topo = model.topology();
    auto loop = [&](const std::vector<int32_t>& l, cv::Scalar col) {
      for (size_t i = 0; i < l.size(); ++i) cv::line(img, img_pt(l[i]), img_pt(l[(i + 1) % l.size()]), col, 1, cv::LINE_AA);
    };
    loop(topo.boundary_loop, cv::Scalar(255, 120, 0));
    loop(topo.inner_lip_loop, cv::Scalar(0, 200, 0));
    for (int i = 0; i < 68; ++i) cv::circle(img, img_pt(topo.landmarks[static_cast<size_t>(i)]), 2, cv::Scalar(0, 0, 255), -1, cv::LINE_AA);
  }
  return img;
}

}  // namespace facebooth
