// Eq. 5: the source face in the target pose, textured from the source frame.
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "pipeline/align/align.h"
#include "pipeline/align/raster.h"
#include "pipeline/common/error.h"

namespace facebooth {

namespace {

int vertex_count(const Topology& topo, const Eigen::VectorXf& face, const char* what) {
  const int k = static_cast<int>(face.size() / 3);
  if (face.size() % 3 != 0 || k == 0) throw Error("align", std::string(what) + " is not a 3K vector");
  for (const auto& t : topo.triangles)
    for (int32_t v : t)
      if (v < 0 || v >= k)
        throw Error("align", std::string(what) + " has " + std::to_string(k) + " vertices, the topology uses vertex " +
                                 std::to_string(v));
  return k;
}

// Screen coordinates (x, y pixels; z = s (R X)_z, away from the camera) of
// c + k (X − c) under `pose`.
Eigen::Matrix3Xf to_screen(const Eigen::VectorXf& face, const Pose& pose, double k) {
  const Eigen::Index n = face.size() / 3;
  const Eigen::Map<const Eigen::Matrix3Xf> X(face.data(), 3, n);
  const Eigen::Vector3d c = X.cast<double>().rowwise().mean();
  Eigen::Matrix3Xf out(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d p = pose.s * (pose.R * (c + k * (X.col(i).cast<double>() - c)));
    out.col(i) = Eigen::Vector3f(static_cast<float>(p.x() + pose.t.x()), static_cast<float>(p.y() + pose.t.y()),
                                 static_cast<float>(p.z()));
  }
  return out;
}

// A depth tolerance for "the same surface": 1 % of the face's on-screen size
// (a pixel's footprint on a steep triangle can span that much depth).
float depth_tolerance(const Eigen::Matrix3Xf& screen) {
  const Eigen::Vector3f lo = screen.rowwise().minCoeff(), hi = screen.rowwise().maxCoeff();
  return std::max(0.5f, 0.01f * std::max(hi.x() - lo.x(), hi.y() - lo.y()));
}

// The farthest z-buffer value among the 2r × 2r pixels around (x, y) (r = 1:
// the bilinear footprint): a point is hidden only if something nearer covers
// all of them, which keeps silhouettes from flickering. Off the image: +inf.
float far_depth(const raster::ZBuffer& z, cv::Size image, float x, float y, int r) {
  const int cx = static_cast<int>(std::floor(x)), cy = static_cast<int>(std::floor(y));
  if (cx - r + 1 < 0 || cy - r + 1 < 0 || cx + r >= image.width || cy + r >= image.height)
    return std::numeric_limits<float>::infinity();
  float far = -std::numeric_limits<float>::infinity();
  for (int yy = cy - r + 1; yy <= cy + r; ++yy)
    for (int xx = cx - r + 1; xx <= cx + r; ++xx) far = std::max(far, z.depth_at(xx, yy));
  return far;
}

// far_depth(z, image, x, y, 1) for every pixel at once: the farthest of the
// 2 × 2 z-buffer values from (cx, cy) = floor(x, y), a table over the box
// grown by a pixel up and left (beyond it all four are +inf, and so is the
// answer), made with four row-wise maxima instead of four bounds-checked
// reads a covered pixel. The same floats as far_depth().
class FarDepth2 {
 public:
  FarDepth2(const raster::ZBuffer& z, cv::Size image) : image_(image) {
    if (z.box.empty()) return;
    box_ = cv::Rect(z.box.x - 1, z.box.y - 1, z.box.width + 1, z.box.height + 1);
    cv::Mat padded(z.box.height + 2, z.box.width + 2, CV_32F, cv::Scalar(std::numeric_limits<float>::infinity()));
    z.depth.copyTo(padded(cv::Rect(1, 1, z.box.width, z.box.height)));
    const int w = box_.width, h = box_.height;
    cv::Mat across;
    cv::max(padded(cv::Rect(0, 0, w, h + 1)), padded(cv::Rect(1, 0, w, h + 1)), across);
    cv::max(across(cv::Rect(0, 0, w, h)), across(cv::Rect(0, 1, w, h)), far_);
  }
  float at(float x, float y) const {
    const int cx = static_cast<int>(std::floor(x)), cy = static_cast<int>(std::floor(y));
    if (cx < 0 || cy < 0 || cx + 1 >= image_.width || cy + 1 >= image_.height) return std::numeric_limits<float>::infinity();
    if (!box_.contains({cx, cy})) return std::numeric_limits<float>::infinity();
    return far_.at<float>(cy - box_.y, cx - box_.x);
  }

 private:
  cv::Size image_;
  cv::Rect box_;
  cv::Mat far_;
};

// Bilinear sample at (x, y) ∈ [0, cols−1] × [0, rows−1]. Done here rather than
// by cv::remap because only the covered pixels need it: remap's per-pixel
// border handling of the uncovered rest cost more than the whole rasterisation.
cv::Vec3b bilinear(const cv::Mat& img, float x, float y) {
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, img.cols - 1), y1 = std::min(y0 + 1, img.rows - 1);
  const float fx = x - static_cast<float>(x0), fy = y - static_cast<float>(y0);
  const cv::Vec3b *r0 = img.ptr<cv::Vec3b>(y0), *r1 = img.ptr<cv::Vec3b>(y1);
  cv::Vec3b out;
  for (int c = 0; c < 3; ++c) {
    const float top = r0[x0][c] + fx * (static_cast<float>(r0[x1][c]) - r0[x0][c]);
    const float bottom = r1[x0][c] + fx * (static_cast<float>(r1[x1][c]) - r1[x0][c]);
    out[c] = cv::saturate_cast<uint8_t>(top + fy * (bottom - top));
  }
  return out;
}

}  // namespace

AlignedFrame align_frame(const Topology& topo, const Eigen::VectorXf& source_face, const Pose& source_pose,
                         const cv::Mat& source_image, const Pose& target_pose, cv::Size target_size,
                         const AlignOptions& options) {
  const int k = vertex_count(topo, source_face, "source face");
  if (source_image.empty() || source_image.type() != CV_8UC3) throw Error("align", "source frame is empty or not BGR");
  if (target_size.width <= 0 || target_size.height <= 0) throw Error("align", "target frame size is empty");
  if (!(options.cover_scale > 0) || !std::isfinite(options.cover_scale))
    throw Error("align", "cover scale must be positive, got " + std::to_string(options.cover_scale));

  const Eigen::Matrix3Xf tgt = to_screen(source_face, target_pose, options.cover_scale);  // Eq. 5
  const Eigen::Matrix3Xf src = to_screen(source_face, source_pose, 1.0);                 // texture coordinates
  const raster::ZBuffer zt = raster::rasterise(topo.triangles, tgt, target_size);
  const raster::ZBuffer zs = raster::rasterise(topo.triangles, src, source_image.size());
  const float tol_s = depth_tolerance(src), tol_t = depth_tolerance(tgt);
  const FarDepth2 source_far(zs, source_image.size());

  std::vector<uint8_t> source_front(topo.triangles.size());
  for (size_t t = 0; t < topo.triangles.size(); ++t) {
    const auto& tri = topo.triangles[t];
    source_front[t] = raster::front_facing(src.col(tri[0]), src.col(tri[1]), src.col(tri[2]));
  }

  AlignedFrame out;
  out.coverage = cv::Mat::zeros(target_size, CV_8U);
  out.image = cv::Mat::zeros(target_size, CV_8UC3);
  out.box = zt.box;  // only the target z-buffer's pixels can be covered
  const float max_u = static_cast<float>(source_image.cols - 1), max_v = static_cast<float>(source_image.rows - 1);
  for (int y = zt.box.y; y < zt.box.y + zt.box.height; ++y) {
    const int32_t* tp = zt.tri.ptr<int32_t>(y - zt.box.y);  // index x − box.x
    const cv::Vec2f* bp = zt.bary.ptr<cv::Vec2f>(y - zt.box.y);
    cv::Vec3b* ip = out.image.ptr<cv::Vec3b>(y);
    uint8_t* cp = out.coverage.ptr<uint8_t>(y);
    for (int x = zt.box.x; x < zt.box.x + zt.box.width; ++x) {
      const int i = x - zt.box.x;
      if (tp[i] < 0 || !source_front[static_cast<size_t>(tp[i])]) continue;
      const auto& tri = topo.triangles[static_cast<size_t>(tp[i])];
      const float b1 = bp[i][0], b2 = bp[i][1], b0 = 1 - b1 - b2;
      const Eigen::Vector3f s = b0 * src.col(tri[0]) + b1 * src.col(tri[1]) + b2 * src.col(tri[2]);
      if (!(s.x() >= 0 && s.y() >= 0 && s.x() <= max_u && s.y() <= max_v)) continue;
      if (s.z() > source_far.at(s.x(), s.y()) + tol_s) continue;  // hidden in the source frame
      ip[x] = bilinear(source_image, s.x(), s.y());
      cp[x] = 255;
    }
  }

  fill_cracks(out, kCrackPx);
  out.target_xy = tgt.topRows<2>();
  out.source_xy = src.topRows<2>();
  std::vector<uint8_t> on_front(static_cast<size_t>(k), 0);
  for (const auto& tri : topo.triangles)
    if (raster::front_facing(tgt.col(tri[0]), tgt.col(tri[1]), tgt.col(tri[2])))
      for (int32_t v : tri) on_front[static_cast<size_t>(v)] = 1;
  out.visible.assign(static_cast<size_t>(k), 0);
  const float max_x = static_cast<float>(target_size.width - 1), max_y = static_cast<float>(target_size.height - 1);
  for (int v = 0; v < k; ++v)
    if (on_front[static_cast<size_t>(v)] && tgt(0, v) >= 0 && tgt(1, v) >= 0 && tgt(0, v) <= max_x && tgt(1, v) <= max_y)
      out.visible[static_cast<size_t>(v)] = tgt(2, v) <= far_depth(zt, target_size, tgt(0, v), tgt(1, v), 2) + tol_t;
  return out;
}

int64_t fill_cracks(AlignedFrame& aligned, int max_px) {
  if (max_px <= 0 || aligned.coverage.empty()) return 0;
  const int r = (max_px + 1) / 2;
  const cv::Rect frame(0, 0, aligned.coverage.cols, aligned.coverage.rows);
  const cv::Rect box = aligned.box.empty() ? frame : aligned.box & frame;
  if (box.empty()) return 0;
  // A closing fills what lies between drawn pixels less than 2r + 1 apart;
  // over the box only (outside it nothing is drawn; the edge reads as undrawn).
  cv::Mat closed;
  cv::morphologyEx(aligned.coverage(box), closed, cv::MORPH_CLOSE,
                   cv::getStructuringElement(cv::MORPH_RECT, {2 * r + 1, 2 * r + 1}), cv::Point(-1, -1), 1,
                   cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat cover = aligned.coverage(box);
  std::vector<cv::Point> cracks;
  for (int y = 0; y < box.height; ++y) {
    const uint8_t *c = closed.ptr<uint8_t>(y), *o = cover.ptr<uint8_t>(y);
    for (int x = 0; x < box.width; ++x)
      if (c[x] && !o[x]) cracks.emplace_back(x, y);
  }
  // Each from the drawn pixels within r of it, as they were before any fill.
  cv::Mat image = aligned.image(box);
  std::vector<cv::Vec3b> fill(cracks.size());
  for (size_t i = 0; i < cracks.size(); ++i) {
    cv::Vec3i sum(0, 0, 0);
    int n = 0;
    for (int y = std::max(0, cracks[i].y - r); y <= std::min(box.height - 1, cracks[i].y + r); ++y) {
      const uint8_t* o = cover.ptr<uint8_t>(y);
      const cv::Vec3b* p = image.ptr<cv::Vec3b>(y);
      for (int x = std::max(0, cracks[i].x - r); x <= std::min(box.width - 1, cracks[i].x + r); ++x)
        if (o[x]) sum += cv::Vec3i(p[x]), ++n;
    }
    // The closing puts a drawn pixel within r of every pixel it adds.
    fill[i] = n > 0 ? cv::Vec3b(static_cast<uint8_t>((sum[0] + n / 2) / n), static_cast<uint8_t>((sum[1] + n / 2) / n),
                                static_cast<uint8_t>((sum[2] + n / 2) / n))
                    : cv::Vec3b(0, 0, 0);
  }
  for (size_t i = 0; i < cracks.size(); ++i) {
    image.at<cv::Vec3b>(cracks[i]) = fill[i];
    cover.at<uint8_t>(cracks[i]) = 255;
  }
  return static_cast<int64_t>(cracks.size());
}

int show_folded_vertices(const Topology& topo, AlignedFrame& aligned) {
  const size_t k = aligned.visible.size();
  if (static_cast<size_t>(aligned.target_xy.cols()) != k) throw Error("align", "visible flags do not match the vertices");
  std::vector<std::vector<int32_t>> next(k);  // the hidden vertices' neighbours
  std::vector<uint8_t> on_mesh(k, 0), on_edge(k, 0);
  for (const auto& tri : topo.triangles)
    for (int i = 0; i < 3; ++i) {
      const size_t v = static_cast<size_t>(tri[i]);
      on_mesh[v] = 1;
      if (!aligned.visible[v]) {
        next[v].push_back(tri[(i + 1) % 3]);
        next[v].push_back(tri[(i + 2) % 3]);
      }
    }
  for (int32_t v : topo.boundary_loop) on_edge[static_cast<size_t>(v)] = 1;
  auto drawn = [&](size_t v) {
    const auto e = static_cast<Eigen::Index>(v);
    const int x = static_cast<int>(std::lround(aligned.target_xy(0, e))), y = static_cast<int>(std::lround(aligned.target_xy(1, e)));
    return x >= 0 && y >= 0 && x < aligned.coverage.cols && y < aligned.coverage.rows && aligned.coverage.at<uint8_t>(y, x);
  };
  // Each connected patch of hidden vertices, found from its first vertex:
  // shown when it is small, off the mesh's edge and drawn at every vertex.
  std::vector<uint8_t> seen(k, 0);
  std::vector<size_t> patch;
  int shown = 0;
  for (size_t first = 0; first < k; ++first) {
    if (aligned.visible[first] || seen[first] || !on_mesh[first]) continue;
    patch.assign(1, first);
    seen[first] = 1;
    bool fold = true;
    for (size_t i = 0; i < patch.size(); ++i) {
      const size_t v = patch[i];
      fold = fold && !on_edge[v] && drawn(v);
      for (int32_t n : next[v]) {
        const size_t u = static_cast<size_t>(n);
        if (aligned.visible[u] || seen[u]) continue;
        seen[u] = 1;
        patch.push_back(u);
      }
    }
    if (!fold || patch.size() > kMaxFoldVertices) continue;
    for (size_t v : patch) aligned.visible[v] = 1;
    shown += static_cast<int>(patch.size());
  }
  return shown;
}

cv::Mat valid_source(const AlignedFrame& aligned, int margin_px) {
  if (aligned.coverage.empty()) return cv::Mat();
  if (margin_px <= 0) return aligned.coverage.clone();
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * margin_px + 1, 2 * margin_px + 1));
  // Only over what can be covered (the box, when align_frame set one): an
  // erosion only shrinks, so the rest is 0 either way, and cv::erode on a
  // region of interest reads its neighbours from the whole frame, so the
  // box's pixels come out as the whole frame's.
  const cv::Rect frame(0, 0, aligned.coverage.cols, aligned.coverage.rows);
  const cv::Rect roi = aligned.box.empty() ? frame : aligned.box & frame;
  cv::Mat out = cv::Mat::zeros(aligned.coverage.size(), CV_8U);
  if (roi.empty()) return out;
  cv::Mat part = out(roi);
  // Beyond the frame edge counts as covered: the edge itself is no hole.
  cv::erode(aligned.coverage(roi), part, kernel, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(255));
  return out;
}

double cover_scale(const Topology& topo, const Eigen::VectorXf& source_face, const Eigen::VectorXf& target_face) {
  vertex_count(topo, source_face, "source face");
  vertex_count(topo, target_face, "target face");
  if (source_face.size() != target_face.size()) throw Error("align", "source and target faces differ in vertex count");
  if (topo.boundary_loop.size() < 3) throw Error("align", "topology has no boundary loop");
  // The outline, not the inner features: tests/align/test_cover_scale.cpp fits
  // a face seen by a close-up wide-angle camera under the scaled-orthographic
  // camera; with the outline its eye spacing and nose-to-mouth come out within
  // 3 % of the long-lens fit's, with the inner features' extent (nose nearest
  // the lens, most magnified) 4–7 % too small.
  auto extent = [&](const Eigen::VectorXf& f) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int32_t v : topo.boundary_loop) c += f.segment<3>(3 * v).cast<double>();
    c /= static_cast<double>(topo.boundary_loop.size());
    double sq = 0;
    for (int32_t v : topo.boundary_loop) sq += (f.segment<3>(3 * v).cast<double>() - c).squaredNorm();
    return std::sqrt(sq / static_cast<double>(topo.boundary_loop.size()));
  };
  const double es = extent(source_face);
  if (!(es > 0)) throw Error("align", "source face has no extent");
  return extent(target_face) / es;
}

}  // namespace facebooth
