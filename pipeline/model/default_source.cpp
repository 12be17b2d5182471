// The built-in default scan set: MediaPipe's canonical face mesh (npm
// @mediapipe/face_mesh, Apache-2.0) with the project's own parametric shapes.
//
// Identity: 10 smooth displacement fields (face width, lower-face length, jaw
// width, nose size, eye spacing, lip thickness, brow height, depth, chin,
// cheeks); 16 identities = the canonical face plus 15 seeded N(0,1) mixtures.
// Expression (5): neutral, smile, surprise, frown, blink. Viseme (5): rest,
// aa (jaw rotation about a pivot behind the ear), oo (pucker), ee (stretch),
// mbp (pressed lips). Like the ICT blendshapes they add to any identity. The
// 68 landmarks are derived from the package's own contour lists (arc-length
// sampling along lips, eyes, brows, face oval; the nose from the midline).
// The canonical mesh stops half an eye spacing above the brow landmarks;
// two rows of forehead are added above it (add_forehead_skirt), so
// the seam can give a target's raised or high brows to the source.
#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>

#include "pipeline/common/error.h"
#include "pipeline/model/boundary.h"
#include "pipeline/model/mediapipe_mesh.h"
#include "pipeline/model/model.h"

namespace facebooth {

namespace {

using Chain = std::vector<int32_t>;
using Vec3 = Eigen::Vector3f;

std::vector<Chain> chains_of(const std::vector<std::array<int32_t, 2>>& pairs) {
  std::vector<Chain> out;
  for (const auto& [a, b] : pairs) {
    if (out.empty() || out.back().back() != a) out.push_back({a});
    out.back().push_back(b);
  }
  return out;
}

struct Geometry {
  const Eigen::Matrix3Xf& v;
  Vec3 p(int32_t i) const { return v.col(i); }
  float mean_y(const Chain& c) const {
    float s = 0;
    for (int32_t i : c) s += v(1, i);
    return s / static_cast<float>(c.size());
  }
  // The chain vertex nearest (by arc length) to fraction f of the chain.
  int32_t at(const Chain& c, float f) const {
    std::vector<float> len(c.size(), 0);
    for (size_t i = 1; i < c.size(); ++i) len[i] = len[i - 1] + (p(c[i]) - p(c[i - 1])).norm();
    const float want = f * len.back();
    size_t best = 0;
    for (size_t i = 1; i < c.size(); ++i)
      if (std::abs(len[i] - want) < std::abs(len[best] - want)) best = i;
    return c[best];
  }
  int32_t nearest2d(float x, float y) const {
    int32_t best = 0;
    float bd = 1e30f;
    for (int32_t i = 0; i < v.cols(); ++i) {
      const float d = (v(0, i) - x) * (v(0, i) - x) + (v(1, i) - y) * (v(1, i) - y);
      if (d < bd) bd = d, best = i;
    }
    return best;
  }
};

Chain oriented(Chain c, bool want_increasing_x, const Geometry& g) {
  if ((g.p(c.front()).x() < g.p(c.back()).x()) != want_increasing_x) std::reverse(c.begin(), c.end());
  return c;
}

float smooth01(float t) {
  t = std::clamp(t, 0.0f, 1.0f);
  return t * t * (3 - 2 * t);
}
float gauss(const Vec3& a, const Vec3& b, float sigma) { return std::exp(-(a - b).squaredNorm() / (2 * sigma * sigma)); }

// The canonical mesh ends half an eye spacing above the brow landmarks.
// A raised brow, a brow dlib reads low, or a tall brow ridge then puts a
// target's real brows in the mesh's top ring, which the seam keeps the
// target's, and they show above the source's (measured on the shared clips:
// vr_4 into d10 looking down). This adds `rings` rows of vertices above the
// forehead part of the outer boundary (the boundary vertices higher than
// `y_from`), each row `step` further out along the surface (the direction
// away from the boundary's inner neighbours, across the boundary), tapering
// to the old boundary over the last `taper` vertices at each temple and from
// |x| = x_full to x_zero (a tenth of a row over the temples, where hair
// hangs). The new triangles keep the mesh's winding; the vertices are appended, so every
// index so far stays valid.
void add_forehead_skirt(Eigen::Matrix3Xf& V, std::vector<std::array<int32_t, 3>>& tris, float y_from, float step,
                        int rings, int taper, float x_full, float x_zero) {
  std::map<int32_t, std::set<int32_t>> around;
  for (const auto& t : tris)
    for (int k = 0; k < 3; ++k) around[t[k]].insert(t[(k + 1) % 3]), around[t[(k + 1) % 3]].insert(t[k]);
  Chain outer;  // the outer boundary: the longest loop
  for (Chain& loop : boundary_loops(tris))
    if (loop.size() > outer.size()) outer = std::move(loop);
  const size_t L = outer.size();
  if (L < 8) throw Error("mesh", "no outer boundary to grow a forehead from");
  // Rotate so the run above y_from is contiguous, with one anchor below at each end.
  size_t low = 0;
  while (low < L && V(1, outer[low]) > y_from) ++low;
  if (low == L) throw Error("mesh", "the whole boundary is above the forehead line");
  std::rotate(outer.begin(), outer.begin() + static_cast<long>(low), outer.end());
  size_t first = 0;
  while (first < L && V(1, outer[first]) <= y_from) ++first;
  size_t last = first;
  while (last + 1 < L && V(1, outer[last + 1]) > y_from) ++last;
  if (first >= L || last - first < 3) throw Error("mesh", "too few boundary vertices above the forehead line");
  Chain arc;  // the anchor before the run, the run, the anchor after it (outer[0] when the run ends the loop)
  for (size_t i = first - 1; i <= last + 1; ++i) arc.push_back(outer[i % L]);
  const std::set<int32_t> on_loop(outer.begin(), outer.end());
  const size_t m = arc.size() - 1;  // arc[0] and arc[m] are the anchors
  std::vector<Vec3> out(arc.size(), Vec3::Zero());
  std::vector<float> scale(arc.size(), 0);
  for (size_t i = 1; i < m; ++i) {
    const Vec3 a = V.col(arc[i]);
    const Vec3 along = (Vec3(V.col(arc[i + 1])) - Vec3(V.col(arc[i - 1]))).normalized();
    Vec3 in = Vec3::Zero();
    int count = 0;
    for (int32_t u : around[arc[i]])
      if (!on_loop.count(u)) in += Vec3(V.col(u)) - a, ++count;
    if (count == 0) throw Error("mesh", "a forehead boundary vertex has no inner neighbour");
    in -= in.dot(along) * along;
    out[i] = -in.normalized();
    // (at least a tenth of a row over the temples: no zero-area triangle)
    scale[i] = smooth01(static_cast<float>(std::min(i, m - i)) / static_cast<float>(taper)) *
               std::max(0.1f, smooth01((x_zero - std::abs(a.x())) / (x_zero - x_full)));
  }
  Chain row = arc;  // the current outer row, anchors included
  for (int r = 1; r <= rings; ++r) {
    Chain grown(arc.size());
    grown[0] = arc[0];
    grown[m] = arc[m];
    for (size_t i = 1; i < m; ++i) {
      const int32_t v = static_cast<int32_t>(V.cols());
      V.conservativeResize(Eigen::NoChange, V.cols() + 1);
      V.col(v) = Vec3(V.col(arc[i])) + static_cast<float>(r) * step * scale[i] * out[i];
      grown[i] = v;
    }
    // row[i] → row[i+1] is a boundary edge of the triangles so far: the new ones run it backwards.
    tris.push_back({row[1], row[0], grown[1]});
    for (size_t i = 1; i + 1 < m; ++i) {
      tris.push_back({row[i + 1], row[i], grown[i]});
      tris.push_back({row[i + 1], grown[i], grown[i + 1]});
    }
    tris.push_back({row[m], row[m - 1], grown[m - 1]});
    row = grown;
  }
}
}  // namespace

ScanSet build_default_scan_set(const std::string& mediapipe_dir) {
  mediapipe::CanonicalMesh mesh = mediapipe::load_canonical_mesh(mediapipe_dir);
  Eigen::Matrix3Xf& V = mesh.vertices;
  Eigen::Index n = V.cols();
  Geometry g{V};

  auto lips = chains_of(mesh.contours.at("lips"));
  auto reye = chains_of(mesh.contours.at("right_eye"));
  auto leye = chains_of(mesh.contours.at("left_eye"));
  auto rbrow = chains_of(mesh.contours.at("right_eyebrow"));
  auto lbrow = chains_of(mesh.contours.at("left_eyebrow"));
  auto oval = chains_of(mesh.contours.at("face_oval"));
  if (lips.size() != 4 || reye.size() != 2 || leye.size() != 2 || rbrow.size() != 2 || lbrow.size() != 2 || oval.size() != 1)
    throw Error(mediapipe_dir + "/face_mesh.js", "contours are not in the expected shape");

  // Our frame: +x towards the subject's left. Mirror if the package's is the other way.
  if (V(0, reye[0].front()) + V(0, reye[0].back()) > V(0, leye[0].front()) + V(0, leye[0].back())) {
    V.row(0) *= -1;
    for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
  }
  // Outward normals towards +z (the viewer).
  double nz = 0;
  for (const auto& t : mesh.triangles) nz += (g.p(t[1]) - g.p(t[0])).cross(g.p(t[2]) - g.p(t[0])).z();
  if (nz < 0)
    for (auto& t : mesh.triangles) std::swap(t[1], t[2]);

  // Lip chains: the inner two are the ones nearer the mouth centre; upper has larger y.
  std::sort(lips.begin(), lips.end(), [&](const Chain& a, const Chain& b) {
    return (g.p(a.front()) - g.p(a.back())).norm() < (g.p(b.front()) - g.p(b.back())).norm();
  });  // inner chains span a shorter corner-to-corner distance
  auto upper_first = [&](Chain& a, Chain& b) {
    if (g.mean_y(a) < g.mean_y(b)) std::swap(a, b);
  };
  upper_first(lips[0], lips[1]);
  upper_first(lips[2], lips[3]);
  const Chain inner_up = oriented(lips[0], true, g), inner_lo = oriented(lips[1], false, g);
  const Chain outer_up = oriented(lips[2], true, g), outer_lo = oriented(lips[3], false, g);
  upper_first(reye[0], reye[1]);
  upper_first(leye[0], leye[1]);
  upper_first(rbrow[0], rbrow[1]);
  upper_first(lbrow[0], lbrow[1]);

  // Normalise: outer eye corners 8.9 cm apart (as the ICT mesh), origin between the eyes.
  const Chain re_up = oriented(reye[0], true, g);  // outer (−x) → inner
  const Chain le_up = oriented(leye[0], true, g);  // inner → outer (+x)
  const float eye_dist = (g.p(le_up.back()) - g.p(re_up.front())).norm();
  const Vec3 mid = 0.5f * (g.p(le_up.back()) + g.p(re_up.front()));
  V.colwise() -= mid;
  V *= 8.9f / eye_dist;

  std::array<int32_t, 68> lm{};
  {
    // Jaw 0–16 along the lower face oval, from eye-outer-corner height on the right to the left.
    Chain loop = oval[0];
    if (loop.front() == loop.back()) loop.pop_back();
    const float y_eye = 0.5f * (g.p(re_up.front()).y() + g.p(le_up.back()).y());
    const size_t chin = static_cast<size_t>(
        std::min_element(loop.begin(), loop.end(), [&](int32_t a, int32_t b) { return V(1, a) < V(1, b); }) - loop.begin());
    std::rotate(loop.begin(), loop.begin() + static_cast<long>(chin), loop.end());
    const float y_chin = V(1, loop[0]);
    const float y_top = y_eye - 0.1f * (y_eye - y_chin);
    Chain right, left;  // walk both ways from the chin up to y_top
    for (size_t i = 0; i < loop.size() && V(1, loop[i]) <= y_top; ++i) right.push_back(loop[i]);
    for (size_t i = loop.size(); i-- > 1 && V(1, loop[i]) <= y_top;) left.push_back(loop[i]);
    if (V(0, right.back()) > 0) std::swap(right, left);
    Chain jaw(right.rbegin(), right.rend());
    jaw.insert(jaw.end(), left.begin() + 1, left.end());
    for (int i = 0; i <= 16; ++i) lm[i] = g.at(jaw, static_cast<float>(i) / 16.0f);
    // Brows: the upper edges, 17–21 outer→inner (right), 22–26 inner→outer (left).
    const Chain rb = oriented(rbrow[0], true, g), lb = oriented(lbrow[0], true, g);
    for (int i = 0; i < 5; ++i) lm[17 + i] = g.at(rb, static_cast<float>(i) / 4.0f);
    for (int i = 0; i < 5; ++i) lm[22 + i] = g.at(lb, static_cast<float>(i) / 4.0f);
    // Eyes.
    const Chain re_lo = oriented(reye[1], true, g), le_lo = oriented(leye[1], true, g);
    lm[36] = re_up.front();
    lm[37] = g.at(re_up, 1.0f / 3);
    lm[38] = g.at(re_up, 2.0f / 3);
    lm[39] = re_up.back();
    lm[40] = g.at(re_lo, 2.0f / 3);
    lm[41] = g.at(re_lo, 1.0f / 3);
    lm[42] = le_up.front();
    lm[43] = g.at(le_up, 1.0f / 3);
    lm[44] = g.at(le_up, 2.0f / 3);
    lm[45] = le_up.back();
    lm[46] = g.at(le_lo, 2.0f / 3);
    lm[47] = g.at(le_lo, 1.0f / 3);
    // Mouth.
    for (int i = 0; i <= 6; ++i) lm[48 + i] = g.at(outer_up, static_cast<float>(i) / 6.0f);
    for (int i = 1; i <= 5; ++i) lm[54 + i] = g.at(outer_lo, static_cast<float>(i) / 6.0f);
    for (int i = 0; i <= 4; ++i) lm[60 + i] = g.at(inner_up, static_cast<float>(i) / 4.0f);
    for (int i = 1; i <= 3; ++i) lm[64 + i] = g.at(inner_lo, static_cast<float>(i) / 4.0f);
    // Nose from the midline: 27 at the inner eye corners' height, 30 the tip (most forward).
    const float de = g.p(lm[42]).x() - g.p(lm[39]).x();
    std::vector<int32_t> midline;
    for (int32_t i = 0; i < n; ++i)
      if (std::abs(V(0, i)) < 0.06f * de) midline.push_back(i);
    auto mid_at = [&](float y) {
      return *std::min_element(midline.begin(), midline.end(),
                               [&](int32_t a, int32_t b) { return std::abs(V(1, a) - y) < std::abs(V(1, b) - y); });
    };
    lm[30] = *std::max_element(midline.begin(), midline.end(), [&](int32_t a, int32_t b) { return V(2, a) < V(2, b); });
    const float y27 = 0.5f * (V(1, lm[39]) + V(1, lm[42])), y30 = V(1, lm[30]);
    lm[27] = mid_at(y27);
    lm[28] = mid_at(y27 + (y30 - y27) / 3);
    lm[29] = mid_at(y27 + 2 * (y30 - y27) / 3);
    const float y33 = y30 + 0.45f * (V(1, lm[51]) - y30);
    lm[33] = mid_at(y33);
    const float yb = V(1, lm[33]) + 0.12f * (y30 - V(1, lm[33]));
    lm[31] = g.nearest2d(-0.48f * de, yb);
    lm[32] = g.nearest2d(-0.25f * de, yb - 0.04f * (y30 - y33));
    lm[34] = g.nearest2d(0.25f * de, yb - 0.04f * (y30 - y33));
    lm[35] = g.nearest2d(0.48f * de, yb);
  }

  // Open the mouth: triangles spanning the inner lips go (annotate() fans the hole shut again).
  std::set<int32_t> inner_set(inner_up.begin(), inner_up.end());
  inner_set.insert(inner_lo.begin(), inner_lo.end());
  std::vector<std::array<int32_t, 3>> tris;
  for (const auto& t : mesh.triangles)
    if (!(inner_set.count(t[0]) && inner_set.count(t[1]) && inner_set.count(t[2]))) tris.push_back(t);

  {  // two rows more forehead, 0.18 eye spacings each, above the eyes' height
    const float eye_y = 0.25f * (V(1, lm[36]) + V(1, lm[39]) + V(1, lm[42]) + V(1, lm[45]));
    const float spacing = (0.5f * (g.p(lm[42]) + g.p(lm[45])) - 0.5f * (g.p(lm[36]) + g.p(lm[39]))).norm();
    const float tail = 0.5f * (std::abs(V(0, lm[17])) + std::abs(V(0, lm[26])));  // the brows' outer ends
    add_forehead_skirt(V, tris, eye_y, 0.18f * spacing, 2, 7, tail - 0.35f * spacing, tail + 0.15f * spacing);
    n = V.cols();
  }

  // --- parametric shapes, as 3 × n displacement fields on the canonical face ---
  const Vec3 eye_r = 0.5f * (g.p(lm[36]) + g.p(lm[39])), eye_l = 0.5f * (g.p(lm[42]) + g.p(lm[45]));
  const float de = (eye_l - eye_r).norm();
  const Vec3 mouth = 0.5f * (g.p(lm[48]) + g.p(lm[54])), tip = g.p(lm[30]), chin = g.p(lm[8]);
  const float mouth_w = (g.p(lm[54]) - g.p(lm[48])).norm();
  const float half_w = V.row(0).cwiseAbs().maxCoeff(), z_mean = V.row(2).mean();
  const Vec3 brow_r = 0.5f * (g.p(lm[19]) + g.p(lm[20])), brow_l = 0.5f * (g.p(lm[23]) + g.p(lm[24]));
  using Field = Eigen::Matrix3Xf;
  auto field = [&](auto&& fn) {
    Field f = Field::Zero(3, n);
    for (Eigen::Index i = 0; i < n; ++i) f.col(i) = fn(Vec3(V.col(i)));
    return f;
  };
  std::vector<Field> identity_fields = {
      field([&](Vec3 p) -> Vec3 { return Vec3(0.06f * p.x(), 0, 0); }),
      field([&](Vec3 p) -> Vec3 { return Vec3(0, 0.08f * std::min(0.0f, p.y() - tip.y()), 0); }),
      field([&](Vec3 p) -> Vec3 { return Vec3(0.08f * p.x() * smooth01((mouth.y() - p.y()) / (mouth.y() - chin.y())), 0, 0); }),
      field([&](Vec3 p) -> Vec3 { return Vec3(0.18f * (p - tip) * gauss(p, tip, 0.35f * de)); }),
      field([&](Vec3 p) -> Vec3 {
        return Vec3(0.05f * de * (gauss(p, eye_l, 0.45f * de) - gauss(p, eye_r, 0.45f * de)), 0, 0);
      }),
      field([&](Vec3 p) -> Vec3 { return Vec3(0, 0.25f * (p.y() - mouth.y()) * gauss(p, mouth, 0.35f * mouth_w), 0); }),
      field([&](Vec3 p) -> Vec3 { return Vec3(0, 0.06f * de * (gauss(p, brow_r, 0.4f * de) + gauss(p, brow_l, 0.4f * de)), 0); }),
      field([&](Vec3 p) -> Vec3 { return Vec3(0, 0, 0.1f * (p.z() - z_mean)); }),
      field([&](Vec3 p) -> Vec3 { return Vec3(0, 0, 0.08f * de * gauss(p, chin, 0.5f * de)); }),
      field([&](Vec3 p) -> Vec3 {
        const Vec3 cr(-0.75f * half_w, tip.y(), p.z()), cl(0.75f * half_w, tip.y(), p.z());
        return Vec3(0.05f * de * (gauss(p, cl, 0.5f * de) - gauss(p, cr, 0.5f * de)), 0, 0);
      }),
  };

  // Jaw weight: 1 on the lower lip, fading in below the mouth line, less at the jaw angles.
  std::vector<cv::Point2f> lower_lip_poly;
  for (int32_t i : outer_lo) lower_lip_poly.emplace_back(V(0, i), V(1, i));
  for (auto it = inner_lo.rbegin(); it != inner_lo.rend(); ++it) lower_lip_poly.emplace_back(V(0, *it), V(1, *it));
  const std::set<int32_t> upper_set(inner_up.begin(), inner_up.end());
  std::vector<float> jaw_w(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    const Vec3 p = V.col(i);
    float w = smooth01((mouth.y() - p.y()) / (0.35f * de));
    w *= 1.0f - 0.6f * smooth01((std::abs(p.x()) - 0.55f * half_w) / (0.4f * half_w));
    if (cv::pointPolygonTest(lower_lip_poly, cv::Point2f(p.x(), p.y()), false) >= 0) w = 1;
    if (std::find(inner_lo.begin(), inner_lo.end(), static_cast<int32_t>(i)) != inner_lo.end() &&
        !upper_set.count(static_cast<int32_t>(i)))
      w = 1;
    if (upper_set.count(static_cast<int32_t>(i))) w = 0;  // the corners stay with the upper lip
    jaw_w[static_cast<size_t>(i)] = w;
  }
  const Vec3 pivot(0, eye_r.y() - 0.3f * de, z_mean - 1.2f * de);
  auto jaw_open = [&](float degrees) {
    Field f = Field::Zero(3, n);
    for (Eigen::Index i = 0; i < n; ++i) {
      const float a = degrees * static_cast<float>(M_PI) / 180.0f * jaw_w[static_cast<size_t>(i)];
      const Vec3 q = V.col(i) - pivot;
      const Vec3 r(q.x(), std::cos(a) * q.y() - std::sin(a) * q.z(), std::sin(a) * q.y() + std::cos(a) * q.z());
      f.col(i) = r - q;
    }
    return f;
  };
  auto lips_w = [&](const Vec3& p) -> float { return gauss(p, mouth, 0.42f * mouth_w); };
  auto corner = [&](const Vec3& p, float up, float out) -> Vec3 {
    Vec3 d = Vec3::Zero();
    for (int side = 0; side < 2; ++side) {
      const Vec3 c = g.p(side ? lm[54] : lm[48]);
      const float sx = side ? 1.0f : -1.0f;
      d += Vec3(sx * out * de, up * de, -0.03f * de) * gauss(p, c, 0.28f * de);
    }
    return d;
  };
  auto blink = [&](const Vec3& p) -> Vec3 {
    Vec3 d = Vec3::Zero();
    for (int side = 0; side < 2; ++side) {
      const Vec3 up = 0.5f * (g.p(lm[37 + 6 * side]) + g.p(lm[38 + 6 * side]));
      const Vec3 lo = 0.5f * (g.p(lm[40 + 6 * side]) + g.p(lm[41 + 6 * side]));
      const Vec3 c = 0.5f * (up + lo);
      if (p.y() >= c.y() - 0.02f * de) d.y() -= 0.9f * (up.y() - lo.y()) * gauss(p, up, 0.22f * de);
    }
    return d;
  };
  std::vector<Field> expr_fields = {
      Field::Zero(3, n),
      field([&](Vec3 p) -> Vec3 {
        return Vec3(corner(p, 0.13f, 0.09f) + Vec3(0, 0.05f * de, 0) * (gauss(p, eye_r - Vec3(0, 0.5f * de, 0), 0.35f * de) +
                                                                       gauss(p, eye_l - Vec3(0, 0.5f * de, 0), 0.35f * de)));
      }),
      field([&](Vec3 p) -> Vec3 {
        return Vec3(0, 0.12f * de * (gauss(p, brow_r, 0.45f * de) + gauss(p, brow_l, 0.45f * de)), 0) - 0.3f * blink(p);
      }),
      field([&](Vec3 p) -> Vec3 {
        const Vec3 ir = g.p(lm[21]), il = g.p(lm[22]);
        return Vec3(Vec3(0.05f * de, -0.08f * de, 0) * gauss(p, ir, 0.35f * de) +
                    Vec3(-0.05f * de, -0.08f * de, 0) * gauss(p, il, 0.35f * de) + corner(p, -0.09f, 0.0f));
      }),
      field(blink),
  };
  std::vector<Field> vis_fields = {
      Field::Zero(3, n),
      jaw_open(13.0f),
      jaw_open(5.0f) + field([&](Vec3 p) -> Vec3 {
        return Vec3(-0.32f * (p.x() - mouth.x()) * lips_w(p), 0, 0.06f * de * lips_w(p));
      }),
      jaw_open(2.5f) + field([&](Vec3 p) -> Vec3 { return Vec3(0.22f * (p.x() - mouth.x()) * lips_w(p), 0, -0.01f * de * lips_w(p)); }),
      field([&](Vec3 p) -> Vec3 {
        return Vec3(0, -0.25f * (p.y() - mouth.y()) * lips_w(p), -0.04f * de * lips_w(p));
      }),
  };

  ScanSet s;
  s.vertex_count = static_cast<int>(n);
  s.n_id = 16;
  s.n_expr = static_cast<int>(expr_fields.size());
  s.n_vis = static_cast<int>(vis_fields.size());
  s.units = "cm";
  s.source = "default: MediaPipe canonical face mesh (npm @mediapipe/face_mesh) + facebooth parametric shapes";
  s.identity_names.push_back("canonical");
  for (int i = 1; i < s.n_id; ++i) s.identity_names.push_back("id" + std::to_string(i));
  s.expression_names = {"neutral", "smile", "surprise", "frown", "blink"};
  s.viseme_names = {"rest", "aa", "oo", "ee", "mbp"};

  std::mt19937 rng(2011);
  std::vector<Field> identities(static_cast<size_t>(s.n_id), Field::Zero(3, n));
  for (int i = 1; i < s.n_id; ++i)
    for (const auto& f : identity_fields) {
      // Box–Muller on mt19937's exactly specified output: the same numbers everywhere.
      const double u1 = (static_cast<double>(rng()) + 1.0) / 4294967297.0, u2 = static_cast<double>(rng()) / 4294967296.0;
      const double z = std::clamp(std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2), -2.5, 2.5);
      identities[static_cast<size_t>(i)] += static_cast<float>(z) * f;
    }
  s.data.resize(3 * n, s.n_id * s.n_expr * s.n_vis);
  for (int i = 0; i < s.n_id; ++i)
    for (int e = 0; e < s.n_expr; ++e)
      for (int v = 0; v < s.n_vis; ++v) {
        const Field f = V + identities[static_cast<size_t>(i)] + expr_fields[static_cast<size_t>(e)] +
                        vis_fields[static_cast<size_t>(v)];
        s.data.col(s.column(i, e, v)) = Eigen::Map<const Eigen::VectorXf>(f.data(), 3 * n);
      }
  s.topology.triangles = tris;
  s.topology.landmarks = lm;
  annotate(s, {});
  return s;
}

}  // namespace facebooth
