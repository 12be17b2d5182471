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
#include <set>

#include "pipeline/common/error.h"
#include "pipeline/model/boundary.h"
#include "pipeline/model/mediapipe_mesh.h"
#include "pipeline/model/model.h"
#include "pipeline/model/scan_columns.h"

namespace facebooth {

namespace {

using Chain = std::vector<int32_t>;
using Vec3 = Eigen::Vector3f;
using Triangles = std::vector<std::array<int32_t, 3>>;
using Landmarks = std::array<int32_t, 68>;
using Field = Eigen::VectorXf;  // a displacement of every vertex, laid out as a scan column

// Takes: a contour's (a, b) index pairs in the package's order. Returns: the
// chains they form (a new chain wherever a pair does not continue the last).
std::vector<Chain> chains_of(const std::vector<std::array<int32_t, 2>>& pairs) {
  std::vector<Chain> out;
  for (const auto& [a, b] : pairs) {
    if (out.empty() || out.back().back() != a) out.push_back({a});
    out.back().push_back(b);
  }
  return out;
}

// Read-only questions about the vertices `v` (3 × n), which it refers to.
struct Geometry {
  const Eigen::Matrix3Xf& v;
  Vec3 p(int32_t i) const { return v.col(i); }
  // The chain's mean y.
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
  // The vertex nearest to (x, y), ignoring depth.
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

// Takes: a chain and the wanted direction. Returns: the chain, reversed if
// its ends do not run that way in x.
Chain oriented(Chain c, bool want_increasing_x, const Geometry& g) {
  if ((g.p(c.front()).x() < g.p(c.back()).x()) != want_increasing_x) std::reverse(c.begin(), c.end());
  return c;
}

// Takes: t. Returns: smoothstep: 0 up to t = 0, 1 from t = 1, a cubic between.
float smooth01(float t) {
  t = std::clamp(t, 0.0f, 1.0f);
  return t * t * (3 - 2 * t);
}
// Takes: two points and a width. Returns: the Gaussian falloff exp(−|a − b|² / 2σ²).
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

// The mesh as it is built up: vertices (3 × n) and consistently wound triangles.
struct Face {
  Eigen::Matrix3Xf V;
  Triangles tris;
};

// The package's contours as chains, before they are told apart: the lips (4:
// two inner, two outer), each eye and brow (2: upper and lower edge) and the
// face oval (1), each in the package's order.
struct RawContours {
  std::vector<Chain> lips, reye, leye, rbrow, lbrow, oval;
};

// The contour chains told apart and oriented.
struct FeatureChains {
  Chain inner_up, inner_lo, outer_up, outer_lo;  // lips; the upper ones run towards +x, the lower ones back
  Chain re_up, re_lo, le_up, le_lo;              // the eyes' upper and lower edges, towards +x
  Chain rb, lb;                                  // the brows' upper edges, towards +x
  Chain oval;                                    // the face oval as listed
};

// Where the parametric shapes are centred and how far they reach, read off the finished face.
struct Anchors {
  Vec3 eye_r, eye_l;              // eye centres (between the corners)
  float de = 0;                   // eye spacing: the distance between the centres
  Vec3 mouth, tip, chin;          // mouth centre (between the corners), nose tip, chin (landmark 8)
  float mouth_w = 0;              // corner to corner
  float half_w = 0, z_mean = 0;   // the widest |x| and the mean depth of the whole mesh
  Vec3 brow_r, brow_l;            // the brows' middles (19–20, 23–24)
  Vec3 corner_r, corner_l;        // the mouth corners (48, 54)
  Vec3 brow_in_r, brow_in_l;      // the brows' inner ends (21, 22)
  std::array<Vec3, 2> lid_up, lid_lo;  // right, left: the middle of each eye's upper and lower lid
};

// Takes: the canonical mesh as loaded from `mediapipe_dir` (named in errors).
// Returns: its contours as chains (chains_of each contour's index pairs).
// Errors: facebooth::Error naming face_mesh.js when a contour has not the
//   expected number of chains.
RawContours contour_chains(const mediapipe::CanonicalMesh& mesh, const std::string& mediapipe_dir) {
  RawContours c{chains_of(mesh.contours.at("lips")),          chains_of(mesh.contours.at("right_eye")),
                chains_of(mesh.contours.at("left_eye")),      chains_of(mesh.contours.at("right_eyebrow")),
                chains_of(mesh.contours.at("left_eyebrow")),  chains_of(mesh.contours.at("face_oval"))};
  if (c.lips.size() != 4 || c.reye.size() != 2 || c.leye.size() != 2 || c.rbrow.size() != 2 || c.lbrow.size() != 2 ||
      c.oval.size() != 1)
    throw Error(mediapipe_dir + "/face_mesh.js", "contours are not in the expected shape");
  return c;
}

// Takes: the mesh as loaded and one edge of each eye (as the package lists them).
// Returns: the mesh in our frame: +x towards the subject's left (mirrored,
//   winding kept, if the package's is the other way) and triangles wound so
//   that the outward normals point to +z (the viewer).
Face in_our_frame(Face f, const Chain& reye_edge, const Chain& leye_edge) {
  Eigen::Matrix3Xf& V = f.V;
  const Geometry g{V};
  if (V(0, reye_edge.front()) + V(0, reye_edge.back()) > V(0, leye_edge.front()) + V(0, leye_edge.back())) {
    V.row(0) *= -1;
    for (auto& t : f.tris) std::swap(t[1], t[2]);
  }
  double nz = 0;
  for (const auto& t : f.tris) nz += (g.p(t[1]) - g.p(t[0])).cross(g.p(t[2]) - g.p(t[0])).z();
  if (nz < 0)
    for (auto& t : f.tris) std::swap(t[1], t[2]);
  return f;
}

// Takes: the vertices in our frame and the raw contour chains.
// Returns: the chains told apart and oriented. Of the lips, the inner two are
//   those spanning the shorter corner-to-corner distance; of each pair, the
//   upper chain is the one with the larger mean y.
FeatureChains told_apart(const Eigen::Matrix3Xf& V, RawContours c) {
  const Geometry g{V};
  std::sort(c.lips.begin(), c.lips.end(), [&](const Chain& a, const Chain& b) {
    return (g.p(a.front()) - g.p(a.back())).norm() < (g.p(b.front()) - g.p(b.back())).norm();
  });
  auto upper_first = [&](std::vector<Chain>& pair) {
    if (g.mean_y(pair[0]) < g.mean_y(pair[1])) std::swap(pair[0], pair[1]);
  };
  std::vector<Chain> inner(c.lips.begin(), c.lips.begin() + 2), outer(c.lips.begin() + 2, c.lips.end());
  for (std::vector<Chain>* pair : {&inner, &outer, &c.reye, &c.leye, &c.rbrow, &c.lbrow}) upper_first(*pair);
  FeatureChains f;
  f.inner_up = oriented(inner[0], true, g);
  f.inner_lo = oriented(inner[1], false, g);
  f.outer_up = oriented(outer[0], true, g);
  f.outer_lo = oriented(outer[1], false, g);
  f.re_up = oriented(c.reye[0], true, g);  // outer (−x) → inner
  f.le_up = oriented(c.leye[0], true, g);  // inner → outer (+x)
  f.re_lo = oriented(c.reye[1], true, g);
  f.le_lo = oriented(c.leye[1], true, g);
  f.rb = oriented(c.rbrow[0], true, g);
  f.lb = oriented(c.lbrow[0], true, g);
  f.oval = c.oval[0];
  return f;
}

// Takes: the vertices in our frame and the eyes' upper edges (re_up ends at
//   the right eye's outer corner, le_up at the left eye's).
// Returns: the vertices moved so the origin lies between the outer eye
//   corners and scaled so they are 8.9 cm apart (as in the ICT mesh).
Eigen::Matrix3Xf normalised(Eigen::Matrix3Xf V, const Chain& re_up, const Chain& le_up) {
  const Geometry g{V};
  const float eye_dist = (g.p(le_up.back()) - g.p(re_up.front())).norm();
  const Vec3 mid = 0.5f * (g.p(le_up.back()) + g.p(re_up.front()));
  V.colwise() -= mid;
  V *= 8.9f / eye_dist;
  return V;
}

// Takes: the normalised vertices, the face oval and the eyes' upper edges.
// Returns: landmarks 0–16, the jaw: evenly spaced (by arc length) along the
//   lower face oval, from a tenth below the outer eye corners' height on the
//   right, through the chin (the oval's lowest vertex), to the left.
std::array<int32_t, 17> jaw_landmarks(const Eigen::Matrix3Xf& V, const Chain& oval, const Chain& re_up,
                                      const Chain& le_up) {
  const Geometry g{V};
  Chain loop = oval;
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
  std::array<int32_t, 17> out{};
  for (int i = 0; i <= 16; ++i) out[static_cast<size_t>(i)] = g.at(jaw, static_cast<float>(i) / 16.0f);
  return out;
}

// Takes: the normalised vertices and the feature chains.
// Returns: the 68 landmarks with the jaw, brows, eyes and mouth set from the
//   chains by arc length; the nose (27–35) is still 0.
Landmarks contour_landmarks(const Eigen::Matrix3Xf& V, const FeatureChains& c) {
  const Geometry g{V};
  Landmarks lm{};
  const std::array<int32_t, 17> jaw = jaw_landmarks(V, c.oval, c.re_up, c.le_up);
  std::copy(jaw.begin(), jaw.end(), lm.begin());
  // Brows: the upper edges, 17–21 outer→inner (right), 22–26 inner→outer (left).
  for (int i = 0; i < 5; ++i) lm[17 + i] = g.at(c.rb, static_cast<float>(i) / 4.0f);
  for (int i = 0; i < 5; ++i) lm[22 + i] = g.at(c.lb, static_cast<float>(i) / 4.0f);
  // Eyes: corners, then the upper lid at thirds, the lower lid back.
  lm[36] = c.re_up.front();
  lm[37] = g.at(c.re_up, 1.0f / 3);
  lm[38] = g.at(c.re_up, 2.0f / 3);
  lm[39] = c.re_up.back();
  lm[40] = g.at(c.re_lo, 2.0f / 3);
  lm[41] = g.at(c.re_lo, 1.0f / 3);
  lm[42] = c.le_up.front();
  lm[43] = g.at(c.le_up, 1.0f / 3);
  lm[44] = g.at(c.le_up, 2.0f / 3);
  lm[45] = c.le_up.back();
  lm[46] = g.at(c.le_lo, 2.0f / 3);
  lm[47] = g.at(c.le_lo, 1.0f / 3);
  // Mouth: the outer lips 48–59, the inner lips 60–67.
  for (int i = 0; i <= 6; ++i) lm[48 + i] = g.at(c.outer_up, static_cast<float>(i) / 6.0f);
  for (int i = 1; i <= 5; ++i) lm[54 + i] = g.at(c.outer_lo, static_cast<float>(i) / 6.0f);
  for (int i = 0; i <= 4; ++i) lm[60 + i] = g.at(c.inner_up, static_cast<float>(i) / 4.0f);
  for (int i = 1; i <= 3; ++i) lm[64 + i] = g.at(c.inner_lo, static_cast<float>(i) / 4.0f);
  return lm;
}

// Takes: the normalised vertices and landmarks with the inner eye corners
//   (39, 42) and the upper lip's middle (51) set.
// Returns: those landmarks with the nose (27–35) set from the midline (|x|
//   under 6 % of the inner corners' spacing): 27 at the inner eye corners'
//   height, 30 the tip (most forward), 28–29 between them, 33 part way to the
//   lip, and the nostrils 31–35 nearest fixed points beside it.
Landmarks with_nose_landmarks(const Eigen::Matrix3Xf& V, Landmarks lm) {
  const Geometry g{V};
  const float de = g.p(lm[42]).x() - g.p(lm[39]).x();
  std::vector<int32_t> midline;
  for (int32_t i = 0; i < V.cols(); ++i)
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
  return lm;
}

// Takes: the triangles and the inner lip chains.
// Returns: the triangles without those spanning the inner lips, so the mouth
//   is a hole (annotate() fans it shut again).
Triangles open_mouth(const Triangles& tris, const Chain& inner_up, const Chain& inner_lo) {
  std::set<int32_t> inner_set(inner_up.begin(), inner_up.end());
  inner_set.insert(inner_lo.begin(), inner_lo.end());
  Triangles out;
  for (const auto& t : tris)
    if (!(inner_set.count(t[0]) && inner_set.count(t[1]) && inner_set.count(t[2]))) out.push_back(t);
  return out;
}

// Takes: the face and its landmarks.
// Returns: the face with two rows more forehead (add_forehead_skirt), 0.18 eye
//   spacings each, above the eyes' height, tapering over the temples from 0.35
//   eye spacings inside the brows' outer ends to 0.15 outside them.
Face with_forehead(Face f, const Landmarks& lm) {
  const Eigen::Matrix3Xf& V = f.V;
  const Geometry g{V};
  const float eye_y = 0.25f * (V(1, lm[36]) + V(1, lm[39]) + V(1, lm[42]) + V(1, lm[45]));
  const float spacing = (0.5f * (g.p(lm[42]) + g.p(lm[45])) - 0.5f * (g.p(lm[36]) + g.p(lm[39]))).norm();
  const float tail = 0.5f * (std::abs(V(0, lm[17])) + std::abs(V(0, lm[26])));  // the brows' outer ends
  add_forehead_skirt(f.V, f.tris, eye_y, 0.18f * spacing, 2, 7, tail - 0.35f * spacing, tail + 0.15f * spacing);
  return f;
}

// Takes: the finished vertices and the landmarks. Returns: the shapes' anchors.
Anchors anchors_of(const Eigen::Matrix3Xf& V, const Landmarks& lm) {
  const Geometry g{V};
  Anchors a;
  a.eye_r = 0.5f * (g.p(lm[36]) + g.p(lm[39]));
  a.eye_l = 0.5f * (g.p(lm[42]) + g.p(lm[45]));
  a.de = (a.eye_l - a.eye_r).norm();
  a.mouth = 0.5f * (g.p(lm[48]) + g.p(lm[54]));
  a.tip = g.p(lm[30]);
  a.chin = g.p(lm[8]);
  a.mouth_w = (g.p(lm[54]) - g.p(lm[48])).norm();
  a.half_w = V.row(0).cwiseAbs().maxCoeff();
  a.z_mean = V.row(2).mean();
  a.brow_r = 0.5f * (g.p(lm[19]) + g.p(lm[20]));
  a.brow_l = 0.5f * (g.p(lm[23]) + g.p(lm[24]));
  a.corner_r = g.p(lm[48]);
  a.corner_l = g.p(lm[54]);
  a.brow_in_r = g.p(lm[21]);
  a.brow_in_l = g.p(lm[22]);
  for (size_t side = 0; side < 2; ++side) {
    a.lid_up[side] = 0.5f * (g.p(lm[37 + 6 * side]) + g.p(lm[38 + 6 * side]));
    a.lid_lo[side] = 0.5f * (g.p(lm[40 + 6 * side]) + g.p(lm[41 + 6 * side]));
  }
  return a;
}

// Takes: the vertices and a displacement as a function of position (Vec3 → Vec3).
// Returns: that displacement at every vertex, as a scan column.
template <class Fn>
Field field(const Eigen::Matrix3Xf& V, Fn&& fn) {
  Field f(3 * V.cols());
  for (Eigen::Index i = 0; i < V.cols(); ++i) f.segment<3>(3 * i) = fn(Vec3(V.col(i)));
  return f;
}

// Takes: the vertices and the anchors. Returns: the 10 identity fields: face
//   width, lower-face length, jaw width, nose size, eye spacing, lip thickness,
//   brow height, depth, chin, cheeks.
std::vector<Field> identity_fields(const Eigen::Matrix3Xf& V, const Anchors& a) {
  const Vec3 &tip = a.tip, &mouth = a.mouth, &chin = a.chin, &eye_r = a.eye_r, &eye_l = a.eye_l;
  const Vec3 &brow_r = a.brow_r, &brow_l = a.brow_l;
  const float de = a.de, mouth_w = a.mouth_w, half_w = a.half_w, z_mean = a.z_mean;
  return {
      field(V, [&](Vec3 p) -> Vec3 { return Vec3(0.06f * p.x(), 0, 0); }),
      field(V, [&](Vec3 p) -> Vec3 { return Vec3(0, 0.08f * std::min(0.0f, p.y() - tip.y()), 0); }),
      field(V, [&](Vec3 p) -> Vec3 { return Vec3(0.08f * p.x() * smooth01((mouth.y() - p.y()) / (mouth.y() - chin.y())), 0, 0); }),
      field(V, [&](Vec3 p) -> Vec3 { return Vec3(0.18f * (p - tip) * gauss(p, tip, 0.35f * de)); }),
      field(V, [&](Vec3 p) -> Vec3 {
        return Vec3(0.05f * de * (gauss(p, eye_l, 0.45f * de) - gauss(p, eye_r, 0.45f * de)), 0, 0);
      }),
      field(V, [&](Vec3 p) -> Vec3 { return Vec3(0, 0.25f * (p.y() - mouth.y()) * gauss(p, mouth, 0.35f * mouth_w), 0); }),
      field(V, [&](Vec3 p) -> Vec3 { return Vec3(0, 0.06f * de * (gauss(p, brow_r, 0.4f * de) + gauss(p, brow_l, 0.4f * de)), 0); }),
      field(V, [&](Vec3 p) -> Vec3 { return Vec3(0, 0, 0.1f * (p.z() - z_mean)); }),
      field(V, [&](Vec3 p) -> Vec3 { return Vec3(0, 0, 0.08f * de * gauss(p, chin, 0.5f * de)); }),
      field(V, [&](Vec3 p) -> Vec3 {
        const Vec3 cr(-0.75f * half_w, tip.y(), p.z()), cl(0.75f * half_w, tip.y(), p.z());
        return Vec3(0.05f * de * (gauss(p, cl, 0.5f * de) - gauss(p, cr, 0.5f * de)), 0, 0);
      }),
  };
}

// Takes: the vertices, the anchors and the lip chains.
// Returns: each vertex's share of the jaw's rotation: 1 on the lower lip,
//   fading in below the mouth line, less at the jaw angles; 0 on the inner
//   upper lip (the corners stay with the upper lip).
std::vector<float> jaw_weights(const Eigen::Matrix3Xf& V, const Anchors& a, const FeatureChains& c) {
  std::vector<cv::Point2f> lower_lip_poly;
  for (int32_t i : c.outer_lo) lower_lip_poly.emplace_back(V(0, i), V(1, i));
  for (auto it = c.inner_lo.rbegin(); it != c.inner_lo.rend(); ++it) lower_lip_poly.emplace_back(V(0, *it), V(1, *it));
  const std::set<int32_t> upper_set(c.inner_up.begin(), c.inner_up.end());
  std::vector<float> jaw_w(static_cast<size_t>(V.cols()));
  for (Eigen::Index i = 0; i < V.cols(); ++i) {
    const Vec3 p = V.col(i);
    float w = smooth01((a.mouth.y() - p.y()) / (0.35f * a.de));
    w *= 1.0f - 0.6f * smooth01((std::abs(p.x()) - 0.55f * a.half_w) / (0.4f * a.half_w));
    if (cv::pointPolygonTest(lower_lip_poly, cv::Point2f(p.x(), p.y()), false) >= 0) w = 1;
    if (std::find(c.inner_lo.begin(), c.inner_lo.end(), static_cast<int32_t>(i)) != c.inner_lo.end() &&
        !upper_set.count(static_cast<int32_t>(i)))
      w = 1;
    if (upper_set.count(static_cast<int32_t>(i))) w = 0;
    jaw_w[static_cast<size_t>(i)] = w;
  }
  return jaw_w;
}

// Takes: the vertices, the anchors, the jaw weights and an angle in degrees.
// Returns: the jaw opened by that angle: each vertex turned about a pivot
//   behind the ear (0.3 eye spacings below the eyes, 1.2 behind the mean
//   depth) by the angle times its jaw weight.
Field jaw_open(const Eigen::Matrix3Xf& V, const Anchors& a, const std::vector<float>& jaw_w, float degrees) {
  const Vec3 pivot(0, a.eye_r.y() - 0.3f * a.de, a.z_mean - 1.2f * a.de);
  Field f(3 * V.cols());
  for (Eigen::Index i = 0; i < V.cols(); ++i) {
    const float t = degrees * static_cast<float>(M_PI) / 180.0f * jaw_w[static_cast<size_t>(i)];
    const Vec3 q = V.col(i) - pivot;
    const Vec3 r(q.x(), std::cos(t) * q.y() - std::sin(t) * q.z(), std::sin(t) * q.y() + std::cos(t) * q.z());
    f.segment<3>(3 * i) = r - q;
  }
  return f;
}

// Takes: a position and the anchors. Returns: how much the lips' shapes move it (1 at the mouth centre).
float lips_weight(const Vec3& p, const Anchors& a) { return gauss(p, a.mouth, 0.42f * a.mouth_w); }

// Takes: a position, the anchors, and how far up and out (eye spacings) the
//   mouth corners go. Returns: the displacement there, both corners pulled.
Vec3 corners_pulled(const Vec3& p, const Anchors& a, float up, float out) {
  Vec3 d = Vec3::Zero();
  for (int side = 0; side < 2; ++side) {
    const Vec3 c = side ? a.corner_l : a.corner_r;
    const float sx = side ? 1.0f : -1.0f;
    d += Vec3(sx * out * a.de, up * a.de, -0.03f * a.de) * gauss(p, c, 0.28f * a.de);
  }
  return d;
}

// Takes: a position and the anchors. Returns: the displacement there of both
//   upper lids closing (most of the way down to the lower lid).
Vec3 lids_closed(const Vec3& p, const Anchors& a) {
  Vec3 d = Vec3::Zero();
  for (size_t side = 0; side < 2; ++side) {
    const Vec3 up = a.lid_up[side], lo = a.lid_lo[side];
    const Vec3 c = 0.5f * (up + lo);
    if (p.y() >= c.y() - 0.02f * a.de) d.y() -= 0.9f * (up.y() - lo.y()) * gauss(p, up, 0.22f * a.de);
  }
  return d;
}

// Takes: the vertices and the anchors. Returns: the 5 expression fields:
//   neutral, smile, surprise, frown, blink.
std::vector<Field> expression_fields(const Eigen::Matrix3Xf& V, const Anchors& a) {
  const float de = a.de;
  return {
      Field::Zero(3 * V.cols()),
      field(V, [&](Vec3 p) -> Vec3 {
        return Vec3(corners_pulled(p, a, 0.13f, 0.09f) +
                    Vec3(0, 0.05f * de, 0) * (gauss(p, a.eye_r - Vec3(0, 0.5f * de, 0), 0.35f * de) +
                                              gauss(p, a.eye_l - Vec3(0, 0.5f * de, 0), 0.35f * de)));
      }),
      field(V, [&](Vec3 p) -> Vec3 {
        return Vec3(0, 0.12f * de * (gauss(p, a.brow_r, 0.45f * de) + gauss(p, a.brow_l, 0.45f * de)), 0) -
               0.3f * lids_closed(p, a);
      }),
      field(V, [&](Vec3 p) -> Vec3 {
        return Vec3(Vec3(0.05f * de, -0.08f * de, 0) * gauss(p, a.brow_in_r, 0.35f * de) +
                    Vec3(-0.05f * de, -0.08f * de, 0) * gauss(p, a.brow_in_l, 0.35f * de) +
                    corners_pulled(p, a, -0.09f, 0.0f));
      }),
      field(V, [&](Vec3 p) -> Vec3 { return lids_closed(p, a); }),
  };
}

// Takes: the vertices, the anchors and the jaw weights. Returns: the 5 viseme
//   fields: rest, aa (the jaw open), oo (pucker), ee (stretch), mbp (pressed lips).
std::vector<Field> viseme_fields(const Eigen::Matrix3Xf& V, const Anchors& a, const std::vector<float>& jaw_w) {
  const float de = a.de;
  const Vec3& mouth = a.mouth;
  return {
      Field::Zero(3 * V.cols()),
      jaw_open(V, a, jaw_w, 13.0f),
      jaw_open(V, a, jaw_w, 5.0f) + field(V, [&](Vec3 p) -> Vec3 {
        return Vec3(-0.32f * (p.x() - mouth.x()) * lips_weight(p, a), 0, 0.06f * de * lips_weight(p, a));
      }),
      jaw_open(V, a, jaw_w, 2.5f) + field(V, [&](Vec3 p) -> Vec3 {
        return Vec3(0.22f * (p.x() - mouth.x()) * lips_weight(p, a), 0, -0.01f * de * lips_weight(p, a));
      }),
      field(V, [&](Vec3 p) -> Vec3 {
        return Vec3(0, -0.25f * (p.y() - mouth.y()) * lips_weight(p, a), -0.04f * de * lips_weight(p, a));
      }),
  };
}

// Takes: the finished face, its landmarks and the identity, expression and viseme fields.
// Returns: the annotated scan set: 16 identities (the canonical face and 15
//   seeded mixtures of the identity fields, each weight N(0,1) within ±2.5)
//   × the expressions × the visemes, each scan face + identity + expression + viseme.
ScanSet scan_set_of(const Face& face, const Landmarks& lm, const std::vector<Field>& identity,
                    const std::vector<Field>& expression, const std::vector<Field>& viseme) {
  ScanSet s;
  s.vertex_count = static_cast<int>(face.V.cols());
  s.n_id = 16;
  s.n_expr = static_cast<int>(expression.size());
  s.n_vis = static_cast<int>(viseme.size());
  s.units = "cm";
  s.source = "default: MediaPipe canonical face mesh (npm @mediapipe/face_mesh) + facebooth parametric shapes";
  s.identity_names.push_back("canonical");
  for (int i = 1; i < s.n_id; ++i) s.identity_names.push_back("id" + std::to_string(i));
  s.expression_names = {"neutral", "smile", "surprise", "frown", "blink"};
  s.viseme_names = {"rest", "aa", "oo", "ee", "mbp"};
  const Field base = Eigen::Map<const Field>(face.V.data(), face.V.size());
  s.data = scan_columns(s, base, sample_identity_offsets(identity, s.n_id, 2011, 2.5), expression, viseme);
  s.topology.triangles = face.tris;
  s.topology.landmarks = lm;
  annotate(s, {});
  return s;
}

}  // namespace

ScanSet build_default_scan_set(const std::string& mediapipe_dir) {
  const mediapipe::CanonicalMesh mesh = mediapipe::load_canonical_mesh(mediapipe_dir);
  const RawContours raw = contour_chains(mesh, mediapipe_dir);
  const Face ours = in_our_frame({mesh.vertices, mesh.triangles}, raw.reye[0], raw.leye[0]);
  const FeatureChains chains = told_apart(ours.V, raw);
  const Eigen::Matrix3Xf V = normalised(ours.V, chains.re_up, chains.le_up);
  const Landmarks lm = with_nose_landmarks(V, contour_landmarks(V, chains));
  const Face face = with_forehead({V, open_mouth(ours.tris, chains.inner_up, chains.inner_lo)}, lm);
  const Anchors a = anchors_of(face.V, lm);
  return scan_set_of(face, lm, identity_fields(face.V, a), expression_fields(face.V, a),
                     viseme_fields(face.V, a, jaw_weights(face.V, a, chains)));
}

}  // namespace facebooth
