// Face region stage (stages.h): the mask on the mesh, its outline and the
// core the seam may not move (§5).
#include <algorithm>
#include <fstream>
#include <iterator>

#include <opencv2/imgcodecs.hpp>

#include "pipeline/common/error.h"
#include "pipeline/replay/stages.h"

namespace facebooth {

namespace {

bool is_painted(const std::string& mask) { return mask.size() > 4 && mask.substr(mask.size() - 4) == ".png"; }

// The painted PNG, checked whole before it is decoded: a PNG cut short makes
// libpng print its own line before failing, so the signature and the closing
// IEND chunk are checked first.
cv::Mat read_painted_png(const std::string& path, cv::Size size) {
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  static const std::string kSignature("\x89PNG\r\n\x1a\n", 8), kEnd("IEND\xae\x42\x60\x82", 8);
  if (bytes.compare(0, 8, kSignature) != 0) throw Error(path, "cannot read the painted mask (not a PNG file)");
  if (bytes.size() < 20 || bytes.compare(bytes.size() - 8, 8, kEnd) != 0)
    throw Error(path, "cannot read the painted mask (truncated PNG: no IEND chunk at its end)");
  const cv::Mat png = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, bytes.data()), cv::IMREAD_GRAYSCALE);
  if (png.empty()) throw Error(path, "cannot read the painted mask (PNG)");
  if (png.size() != size)
    throw Error(path, "painted mask is " + std::to_string(png.cols) + "x" + std::to_string(png.rows) +
                          ", the target is " + std::to_string(size.width) + "x" + std::to_string(size.height));
  return png;
}

// The painted mask's vertices: those its paint covers on the target's first
// tracked frame.
std::vector<uint8_t> painted_region(const std::string& path, const FaceModel& model, const TrackedClip& target,
                                    cv::Size size) {
  const cv::Mat png = read_painted_png(path, size);
  const Track& tt = target.track;
  size_t first = 0;
  while (first < tt.frames.size() && !tt.frames[first].tracked) ++first;
  const AlignedFrame self = align_frame(model.topology(), tt.face(model, first), tt.frames[first].pose,
                                        FrameCursor(target.video, tt.frames.size()).at(first), tt.frames[first].pose,
                                        size);
  std::vector<uint8_t> mask = painted_mask(model.topology(), png, self.target_xy, self.visible);
  if (std::none_of(mask.begin(), mask.end(), [](uint8_t v) { return v != 0; }))
    throw Error(path, "the painted mask covers none of the target's face (paint the part to replace, non-black)");
  return mask;
}

// Mask "face": the brows, eyes, nose and mouth, and everything `rings`
// rings inside the outline, so the seam chooses only in the outer rings,
// where a different person's face meets the target's head. Measured (facebooth
// eval --source, descriptor): frames nearer the source 0.55 -> 0.80 (d18 ->
// vr_4) and 0.71 -> 0.91 (vr_4 -> d10) against the features-only core,
// flicker and seam visibility unchanged. Above the eyes two rings more: the
// forehead's and temples' outer rows (the default model's added ones among
// them) are the seam's to choose, so where the source's hair lies across a
// forehead corner or a temple the cut passes inside it (the target's own
// brows are held by each frame's features).
std::vector<int32_t> face_core(const FaceModel& model, const std::vector<uint8_t>& mask, int rings) {
  const Topology& topo = model.topology();
  std::vector<int32_t> core;
  for (int32_t v : default_core(model))
    if (mask[static_cast<size_t>(v)]) core.push_back(v);
  if (rings > 0) {
    const Eigen::VectorXf mean_face = model.face(model.mean());
    float eye_y = 0;
    for (int l = 36; l <= 47; ++l) eye_y += mean_face(3 * topo.landmarks[static_cast<size_t>(l)] + 1) / 12.0f;
    std::vector<uint8_t> deep(mask.size(), 0);
    for (int32_t v : mask_core(topo, mask, rings + 2)) deep[static_cast<size_t>(v)] = 1;
    for (int32_t v : mask_core(topo, mask, rings))
      if (deep[static_cast<size_t>(v)] || mean_face(3 * v + 1) <= eye_y) core.push_back(v);
  }
  std::sort(core.begin(), core.end());
  core.erase(std::unique(core.begin(), core.end()), core.end());
  return core;
}

// Where a frame's own features may join the core: the mask less its outline
// and the outline's one-ring, and less the mesh's own boundary.
std::vector<uint8_t> inner_region(const Topology& topo, const std::vector<uint8_t>& mask,
                                  const std::vector<int32_t>& boundary) {
  std::vector<uint8_t> inner = mask;
  std::vector<uint8_t> ring(mask.size(), 0);
  for (int32_t v : boundary) ring[static_cast<size_t>(v)] = 1;
  for (const auto& t : topo.triangles)
    if (ring[static_cast<size_t>(t[0])] == 1 || ring[static_cast<size_t>(t[1])] == 1 || ring[static_cast<size_t>(t[2])] == 1)
      for (int32_t v : t) inner[static_cast<size_t>(v)] = 0;
  for (int32_t v : topo.boundary_loop) inner[static_cast<size_t>(v)] = 0;
  return inner;
}

}  // namespace

FaceRegion face_region(const ReplayOptions& o, const FaceModel& model, const TrackedClip& target, cv::Size size) {
  const Topology& topo = model.topology();
  FaceRegion r;
  r.mask = is_painted(o.mask) ? painted_region(o.mask, model, target, size) : region_mask(topo, o.mask);
  r.boundary = mask_boundary(topo, r.mask);
  r.frame_features = o.mask == "face";
  if (r.frame_features) r.core = face_core(model, r.mask, o.core_rings);
  if (r.core.empty()) r.core = mask_core(topo, r.mask);
  r.inner = inner_region(topo, r.mask, r.boundary);
  return r;
}

}  // namespace facebooth
