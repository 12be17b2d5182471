#include "synthetic_face.h"

#include <opencv2/imgproc.hpp>

namespace facebooth::test {

namespace {

std::vector<cv::Point> pts(const std::array<cv::Point2f, 68>& lm, int from, int to, cv::Point2f shift = {0, 0}) {
  std::vector<cv::Point> p;
  for (int i = from; i <= to; ++i) p.emplace_back(cvRound(lm[static_cast<size_t>(i)].x + shift.x), cvRound(lm[static_cast<size_t>(i)].y + shift.y));
  return p;
}

cv::Point2f centre(const std::array<cv::Point2f, 68>& lm, int from, int to) {
  cv::Point2f s(0, 0);
  for (int i = from; i <= to; ++i) s += lm[static_cast<size_t>(i)];
  return s / static_cast<float>(to - from + 1);
}

}  // namespace

const FaceModel& synthetic_model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}

SyntheticFace synthetic_face(const SyntheticOptions& o) {
  const FaceModel& model = synthetic_model();
  const Topology& topo = model.topology();
  const Eigen::VectorXf face = model.face(model.mean());
  std::vector<int32_t> all(static_cast<size_t>(model.vertex_count()));
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int32_t>(i);
  // Scale so the eyes are 90 px apart, face centred.
  Eigen::Matrix2Xd xy = project(Pose::frontal(1, {0, 0}), face, all);
  auto eye = [&](int from) {
    Eigen::Vector2d s(0, 0);
    for (int i = from; i < from + 6; ++i) s += xy.col(topo.landmarks[static_cast<size_t>(i)]);
    return Eigen::Vector2d(s / 6);
  };
  const double s = 90.0 / (eye(42) - eye(36)).norm();
  const Eigen::Vector2d mid = (eye(36) + eye(42)) / 2;
  xy = project(Pose::frontal(s, Eigen::Vector2d(240 + o.shift.x, 200 + o.shift.y) - s * mid), face, all);

  SyntheticFace f;
  f.iod = 90;
  const cv::Size size(480, 480);
  cv::Mat img(size, CV_8UC3, cv::Scalar(180, 120, 40));
  std::array<cv::Point2f, 68> lm{};
  for (size_t i = 0; i < 68; ++i) lm[i] = {static_cast<float>(xy(0, topo.landmarks[i])), static_cast<float>(xy(1, topo.landmarks[i]))};
  const cv::Point2f eyes_mid = (centre(lm, 36, 41) + centre(lm, 42, 47)) * 0.5f;
  cv::ellipse(img, cv::Point(cvRound(eyes_mid.x), cvRound(eyes_mid.y - 80)), cv::Size(118, 125), 0, 0, 360, o.hair, cv::FILLED);
  cv::Mat face_mask = cv::Mat::zeros(size, CV_8U);
  for (const auto& t : topo.triangles) {
    const cv::Point p[3] = {{cvRound(xy(0, t[0])), cvRound(xy(1, t[0]))}, {cvRound(xy(0, t[1])), cvRound(xy(1, t[1]))},
                            {cvRound(xy(0, t[2])), cvRound(xy(1, t[2]))}};
    cv::fillConvexPoly(face_mask, p, 3, 255);
  }
  img.setTo(o.skin, face_mask);
  // The neck, so the face does not float.
  cv::rectangle(img, cv::Point(cvRound(lm[8].x - 45), cvRound(lm[8].y - 20)), cv::Point(cvRound(lm[8].x + 45), 480), o.skin, cv::FILLED);
  f.brows = cv::Mat::zeros(size, CV_8U);
  const cv::Point2f lift(0, static_cast<float>(3 - o.brow_lift * f.iod));
  for (int from : {17, 22}) cv::polylines(f.brows, pts(lm, from, from + 4, lift), false, 255, 7);
  img.setTo(cv::Scalar(50, 60, 80), f.brows);
  for (int from : {36, 42}) {
    cv::fillPoly(img, std::vector<std::vector<cv::Point>>{pts(lm, from, from + 5)}, cv::Scalar(225, 225, 225));
    const cv::Point2f c = centre(lm, from, from + 5);
    cv::circle(img, cv::Point(cvRound(c.x), cvRound(c.y)), 6, cv::Scalar(60, 40, 30), cv::FILLED);
  }
  cv::fillPoly(img, std::vector<std::vector<cv::Point>>{pts(lm, 48, 59)}, cv::Scalar(80, 80, 180));
  cv::fillPoly(img, std::vector<std::vector<cv::Point>>{pts(lm, 60, 67)}, cv::Scalar(40, 30, 60));
  cv::RNG rng(o.seed);
  if (o.fringe) {
    // Hair from the top of the face down to 0.3 IOD above the left brow, left of the centre line.
    f.fringe = cv::Mat::zeros(size, CV_8U);
    const int bottom = cvRound(std::min(lm[19].y, lm[20].y) - 27);
    cv::rectangle(f.fringe, cv::Point(cvRound(lm[17].x) - 5, 0), cv::Point(cvRound(eyes_mid.x) - 5, bottom), 255, cv::FILLED);
    f.fringe &= face_mask;
    img.setTo(o.hair, f.fringe);
    for (int k = 0; k < 120; ++k) {  // strands: lighter and darker lines
      const cv::Point a(rng.uniform(cvRound(lm[17].x), cvRound(eyes_mid.x) - 8), rng.uniform(60, bottom));
      const double d = rng.uniform(-25.0, 25.0);
      cv::Mat strand = cv::Mat::zeros(size, CV_8U);
      cv::line(strand, a, a + cv::Point(rng.uniform(-6, 6), 12), 255, 1);
      strand &= f.fringe;
      img.setTo(o.hair + cv::Scalar(d, d, d), strand);
    }
  }
  if (o.glasses) {
    f.rims = cv::Mat::zeros(size, CV_8U);
    for (int from : {36, 42}) {
      const cv::Point2f c = centre(lm, from, from + 5);
      cv::ellipse(f.rims, cv::Point(cvRound(c.x), cvRound(c.y + 4)), cv::Size(38, 26), 0, 0, 360, 255, 2);
    }
    const cv::Point2f l = centre(lm, 36, 41), r = centre(lm, 42, 47);
    cv::line(f.rims, cv::Point(cvRound(l.x + 38), cvRound(l.y)), cv::Point(cvRound(r.x - 38), cvRound(r.y)), 255, 2);
    cv::line(f.rims, cv::Point(cvRound(l.x - 38), cvRound(l.y)), cv::Point(cvRound(l.x - 58), cvRound(l.y - 2)), 255, 2);
    cv::line(f.rims, cv::Point(cvRound(r.x + 38), cvRound(r.y)), cv::Point(cvRound(r.x + 58), cvRound(r.y - 2)), 255, 2);
    img.setTo(cv::Scalar(35, 35, 35), f.rims);
  }
  cv::Mat noise(size, CV_16SC3);
  rng.fill(noise, cv::RNG::NORMAL, 0, 3);
  cv::Mat img16;
  img.convertTo(img16, CV_16SC3);
  img16 += noise;
  img16.convertTo(img, CV_8UC3);
  cv::GaussianBlur(img, img, {3, 3}, 0.6);
  // Clean skin: the right forehead (away from the fringe) and both cheeks.
  f.clean_skin = cv::Mat::zeros(size, CV_8U);
  const cv::Point2f le = centre(lm, 36, 41), re = centre(lm, 42, 47);
  cv::rectangle(f.clean_skin, cv::Point(cvRound(eyes_mid.x + 10), cvRound(lm[24].y - 45)), cv::Point(cvRound(re.x + 20), cvRound(lm[24].y - 25)), 255, cv::FILLED);
  for (const cv::Point2f& e : {le, re})
    cv::rectangle(f.clean_skin, cv::Point(cvRound(e.x - 18), cvRound(e.y + 45)), cv::Point(cvRound(e.x + 18), cvRound(e.y + 70)), 255, cv::FILLED);
  f.image = img;
  f.input.image = img;
  f.input.landmarks = lm;
  f.input.xy = xy.cast<float>();
  return f;
}

}  // namespace facebooth::test
