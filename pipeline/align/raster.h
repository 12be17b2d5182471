// facebooth align: the small z-buffer rasteriser behind align_frame (also used
// by tests to draw ground-truth frames).
//
// Why our own: OpenCV has no z-buffer and no per-pixel barycentrics
// (fillConvexPoly only paints a flat colour), and an OpenGL context is not
// available on the appliance's headless build. Orthographic depth is linear
// in screen space, so barycentric interpolation is exact and the whole thing
// is ~60 lines.
//
// Contract: screen = 3 × K (x, y in pixels, pixel centres at integer
//   coordinates; z grows away from the camera). Triangles that are
//   back-facing on screen (x right, y down, z away is right-handed, so a
//   triangle whose outside faces the camera has a negative 2D cross product)
//   or degenerate are skipped. For every pixel centre inside (edges
//   inclusive) a front-facing triangle, the nearest triangle wins.
// Guarantees: the buffers cover only `box`, the bounding box of the
//   front-facing triangles clipped to the image (empty when none is drawn);
//   triangle()/depth_at() answer for any pixel of the image, −1 and +inf
//   outside box or where nothing is drawn; inside, bary holds (b1, b2) of the
//   winning triangle (b0 = 1 − b1 − b2).
// Cost: O(box area + Σ bounding-box area of the triangles): nothing is
//   allocated or cleared for the rest of the frame (a face fills a fraction
//   of a 720p frame; a full-frame buffer cost more than the drawing).
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace facebooth::raster {

struct ZBuffer {
  cv::Rect box;   // the image pixels the buffers below cover (row y of a buffer is image row box.y + y)
  cv::Mat depth;  // CV_32F, box-sized
  cv::Mat tri;    // CV_32S, triangle index or −1
  cv::Mat bary;   // CV_32FC2, (b1, b2); undefined where tri = −1
  // At image pixel (x, y): the winning triangle (−1: none) and its depth (+inf: none).
  int triangle(int x, int y) const {
    return box.contains({x, y}) ? tri.at<int32_t>(y - box.y, x - box.x) : -1;
  }
  float depth_at(int x, int y) const {
    return box.contains({x, y}) ? depth.at<float>(y - box.y, x - box.x) : std::numeric_limits<float>::infinity();
  }
};

// True when the triangle (a, b, c) faces the camera (negative 2D cross product).
inline bool front_facing(const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c) {
  return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x()) < 0;
}

ZBuffer rasterise(const std::vector<std::array<int32_t, 3>>& triangles, const Eigen::Matrix3Xf& screen, cv::Size size);

}  // namespace facebooth::raster
