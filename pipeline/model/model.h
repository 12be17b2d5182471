// facebooth model: the multilinear face model of Dale et al. 2011, §4 (after Vlasic et al. 2005).
//
// Takes: a ScanSet — meshes in correspondence indexed identity × expression ×
//   viseme (the data tensor D, 3K × D_id × D_expr × D_vis) with one Topology
//   (triangles + annotations) — built by build_ict_scan_set() from the ICT Face
//   Model Light or by build_default_scan_set() from MediaPipe's canonical mesh.
// Guarantees:
//   - FaceModel::build() does the N-mode SVD: U_i = leading left singular
//     vectors of the mode-i unfolding (i = id, expr, vis, each truncated to its
//     rank), the vertex mode kept whole, M = D ×2 U_idᵀ ×3 U_exprᵀ ×4 U_visᵀ.
//     Row d of U_i holds scan d's coordinates for attribute i, so with full
//     ranks face({U_id.row(i), U_expr.row(e), U_vis.row(v)}) reproduces scan
//     (i, e, v) to float precision. Deterministic (fixed sign convention).
//   - face()                 Eq. 1   f = M ×2 w_idᵀ ×3 w_exprᵀ ×4 w_visᵀ
//   - attribute_matrix()     Eq. 2   A_i with the other two attributes fixed
//   - fit_attribute()        Eq. 3–4 least-squares w_i for target vertex
//     positions g, solved by LDLT on the normal equations with a ridge that
//     pulls towards the attribute's mean weights and an affine-combination
//     constraint that fixes the multilinear scale gauge (never an explicit
//     inverse; w = 0 is not a face here because the tensor is not mean-centred).
//   - Pose / fit_pose() / fit_attribute_2d() / fit_markers(): the same fit on
//     the (x, y) of a vertex subset against 2D image markers through a
//     scaled-orthographic pose (s, R, t), and the paper's alternation of pose
//     and per-attribute fits for initialisation.
//   - save()/load(): versioned binary file with a content hash (XXH64 of the
//     payload); a wrong, truncated, corrupt or newer-version file is an Error
//     naming the file and the problem.
// Cost: face() is one (3K × R) mat-vec, R = r_id·r_expr·r_vis (≈ 1 ms for
//   2 k vertices, R = 400); a one-attribute fit on a 68-vertex subset is tens
//   of µs (bench/bench_model). build() is O(3K·N²) with N scans (≈ 1 s).
// Errors: facebooth::Error, one line naming the input.
// Thread-safety: a built or loaded FaceModel is immutable; share it freely.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

namespace facebooth {

enum class Attribute { Identity = 0, Expression = 1, Viseme = 2 };
const char* attribute_name(Attribute a);

// The mesh the model lives on, and its annotations. Vertex indices are 0-based.
struct Topology {
  // Counter-clockwise seen from outside (model frame: +x subject's left,
  // +y up, +z out of the face towards the viewer).
  std::vector<std::array<int32_t, 3>> triangles;
  // The 68 iBUG/dlib landmarks: 0–16 jaw (0 on the subject's right), 17–26
  // brows, 27–35 nose, 36–47 eyes, 48–67 mouth (60–67 inner lips).
  std::array<int32_t, 68> landmarks{};
  // Closed loop along the inner lips: from the right mouth corner along the
  // upper lip to the left corner, then back along the lower lip (retiming, Eq. 6).
  std::vector<int32_t> inner_lip_loop;
  int32_t lower_lip_centre = -1;  // the vertex the paper's Fig. 4 plots
  // The outer boundary of the mesh as a closed loop (the seam's "target" labels).
  std::vector<int32_t> boundary_loop;
  // Named vertex sets for partial replacement: "face", "eyes", "eyes-nose", "mouth".
  std::map<std::string, std::vector<int32_t>> regions;
  // Vertices added to close the eye and mouth holes (fan centres), if any.
  std::vector<int32_t> hole_centres;
};

struct ScanSet {
  int vertex_count = 0;
  int n_id = 0, n_expr = 0, n_vis = 0;
  // 3K × (n_id·n_expr·n_vis); scan (i, e, v) is column (i·n_expr + e)·n_vis + v,
  // laid out x0 y0 z0 x1 y1 z1 … in the model frame's units.
  Eigen::MatrixXf data;
  Topology topology;
  std::vector<std::string> identity_names, expression_names, viseme_names;
  std::string source;  // human-readable provenance, e.g. "ict:…" or "default:mediapipe …"
  std::string units;   // "cm"

  int column(int id, int expr, int vis) const { return (id * n_expr + expr) * n_vis + vis; }
};

struct Weights {
  Eigen::VectorXf id, expr, vis;
  const Eigen::VectorXf& of(Attribute a) const;
  Eigen::VectorXf& of(Attribute a);
};

struct ModelRanks {
  int id = 0, expr = 0, vis = 0;  // 0 = keep the full rank of that mode
};

class FaceModel {
 public:
  FaceModel() = default;
  static FaceModel build(const ScanSet& scans, ModelRanks ranks = {});

  int vertex_count() const { return vertex_count_; }
  int rank(Attribute a) const { return static_cast<int>(modes_[idx(a)].cols()); }
  int scans(Attribute a) const { return static_cast<int>(modes_[idx(a)].rows()); }
  const Topology& topology() const { return topology_; }
  const std::string& source() const { return source_; }
  const std::string& units() const { return units_; }
  const std::vector<std::string>& names(Attribute a) const { return names_[idx(a)]; }
  // U_i: scans(a) × rank(a); row d = the original scan d's coordinates.
  const Eigen::MatrixXf& mode_matrix(Attribute a) const { return modes_[idx(a)]; }
  const Eigen::VectorXf& mean_weights(Attribute a) const { return means_[idx(a)]; }
  Weights mean() const { return {means_[0], means_[1], means_[2]}; }
  // The weights that reproduce scan (id, expr, vis): rows of the mode matrices.
  Weights scan_weights(int id, int expr, int vis) const;
  // Weights from a named (or numbered) scan of each attribute, e.g. ("mean", "smile", "aa").
  Weights named_weights(const std::string& id, const std::string& expr, const std::string& vis) const;

  // Eq. 1: all vertices, 3K floats (x0 y0 z0 x1 …).
  Eigen::VectorXf face(const Weights& w) const;
  // Eq. 1 restricted to `vertices` (3·|vertices| floats, in that order).
  Eigen::VectorXf face(const Weights& w, const std::vector<int32_t>& vertices) const;
  // Eq. 2: A_a (3·|vertices| × rank(a)) with the other two attributes fixed at
  // `w`; `vertices` empty = all. face(w) == A_a · w.of(a).
  Eigen::MatrixXf attribute_matrix(Attribute a, const Weights& w,
                                   const std::vector<int32_t>& vertices = {}) const;
  // Eq. 3–4: argmin ‖g − A_a w‖² + μ‖w − mean_a‖², μ = ridge · tr(AᵀA)/rank(a),
  // subject to meanᵀw = meanᵀmean: the weights are an affine combination of
  // the attribute's scans, which fixes the multilinear scale gauge (Eq. 1 is
  // homogeneous in each w, so a face ×k and weights ×k are otherwise the same).
  Eigen::VectorXf fit_attribute(Attribute a, const Weights& w, const Eigen::VectorXf& g,
                                float ridge = 1e-4f, const std::vector<int32_t>& vertices = {}) const;

  // Hex XXH64 of the file payload: identifies the model (tracks carry it).
  const std::string& hash() const { return hash_; }
  void save(const std::string& path) const;  // atomic (temp + rename)
  static FaceModel load(const std::string& path);
  // $FACEBOOTH_MODEL, else "default.fbm" in the data folders (paths.h).
  static std::string default_path();

  static constexpr uint32_t kFileVersion = 1;

 private:
  static int idx(Attribute a) { return static_cast<int>(a); }
  void finalize();  // permuted cores + hash, after build or load
  std::string payload() const;
  std::string compute_hash() const;  // model_file.cpp

  int vertex_count_ = 0;
  Topology topology_;
  std::string source_, units_;
  std::array<std::vector<std::string>, 3> names_;
  std::array<Eigen::MatrixXf, 3> modes_;
  std::array<Eigen::VectorXf, 3> means_;
  // core_[a]: R × 3K, column j = coefficients of coordinate j with attribute a's
  // index varying slowest, so Eq. 2 for a is one small mat-vec per coordinate.
  // core_[0] is M itself (order id, expr, vis).
  std::array<Eigen::MatrixXf, 3> core_;
  std::string hash_;
};

// --- scaled-orthographic pose and 2D marker fits (§4 "Initialization") -------

// Image position of model point X: p = s · (R X)_xy + t (Eq. 5's camera); image
// axes x right, y down; (R X)_z grows away from the camera (visibility only).
// The frontal pose is R = Rx(180°), which maps the model's +y up / +z out to
// the image's y down / z away.
struct Pose {
  double s = 1;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector2d t = Eigen::Vector2d::Zero();

  static Pose frontal(double s, Eigen::Vector2d t);
  Eigen::Vector2d project(const Eigen::Vector3d& X) const;
  // Yaw, pitch, roll in degrees relative to frontal (for people and tests).
  Eigen::Vector3d euler_deg() const;
};

// Image positions of `vertices` of a 3K face vector: 2 × |vertices|.
Eigen::Matrix2Xd project(const Pose& pose, const Eigen::VectorXf& face, const std::vector<int32_t>& vertices);

// Least-squares scaled-orthographic pose from 3D points X (3 × n) to image
// points p (2 × n), n ≥ 4, optional per-point weights: an affine camera by
// linear least squares, projected to the nearest scaled rotation, then
// Gauss–Newton on (s, R, t). `init` (if given) seeds Gauss–Newton instead.
Pose fit_pose(const Eigen::Matrix3Xd& X, const Eigen::Matrix2Xd& p,
              const Eigen::VectorXd& point_weights = {}, const Pose* init = nullptr);

// Eq. 3–4 on 2D markers: w_a minimising Σ_k ‖p_k − s (R A_a,k w)_xy − t‖² plus
// the ridge, with the pose and the other two attributes fixed. This is the
// paper's "inverse pose transformation" done exactly: the markers are
// compared in the image, so the unknown depth of a marker never enters.
Eigen::VectorXf fit_attribute_2d(const FaceModel& model, Attribute a, const Weights& w,
                                 const Pose& pose, const std::vector<int32_t>& vertices,
                                 const Eigen::Matrix2Xd& markers, float ridge = 1e-3f);

// Eq. 4's normal equations on 2D markers for one attribute and one frame,
// with per-marker weights: sum them over frames to fit an attribute that a
// whole sequence shares (identity), then solve_attribute(). `weight_sum` is
// Σ marker weights (for people; the solve does not need it).
struct AttributeSystem {
  Eigen::MatrixXf ata;  // Bᵀ W B, rank(a) × rank(a)
  Eigen::VectorXf atg;  // Bᵀ W y
  double weight_sum = 0;
  AttributeSystem& operator+=(const AttributeSystem& o);
};
AttributeSystem attribute_system_2d(const FaceModel& model, Attribute a, const Weights& w, const Pose& pose,
                                    const std::vector<int32_t>& vertices, const Eigen::Matrix2Xd& markers,
                                    const Eigen::VectorXd& marker_weights = {});
// argmin of the system plus μ‖w − mean‖² (μ = ridge·tr(AᵀA)/rank, as fit_attribute)
// plus, when `prior` is given, τ‖w − prior‖² with τ = prior_weight·tr(AᵀA)/rank
// (a temporal smoothness term: prior = the previous frame's weights), under
// the affine gauge constraint meanᵀw = meanᵀmean. An empty system (no
// markers) returns the prior, or the mean.
Eigen::VectorXf solve_attribute(const FaceModel& model, Attribute a, const AttributeSystem& system, float ridge,
                                const Eigen::VectorXf* prior = nullptr, float prior_weight = 0);

struct MarkerFit {
  Pose pose;
  Weights weights;
  double rms_px = 0;  // RMS image distance of the fitted vertices to the markers
};
struct MarkerFitOptions {
  int rounds = 4;           // pose, then each free attribute, per round
  bool fit_identity = true; // false: identity held (tracking with a known identity)
  float ridge = 1e-3f;
};
// The paper's initialisation: pose from markers ↔ vertices, then alternate
// per-attribute fits. `start` seeds the weights (mean weights if empty).
MarkerFit fit_markers(const FaceModel& model, const std::vector<int32_t>& vertices,
                      const Eigen::Matrix2Xd& markers, const MarkerFitOptions& options = {},
                      const Weights* start = nullptr);

// --- pictures ------------------------------------------------------------------

// A shaded picture of face(w), size × size, orthographic, turned by yaw and
// pitch (degrees); with `annotations`, the landmarks (red), inner-lip loop
// (green) and boundary loop (blue) are drawn on top. For people to check.
cv::Mat render_face(const FaceModel& model, const Weights& w, int size = 512, double yaw_deg = 0,
                    double pitch_deg = 0, bool annotations = true);

// --- scan-set sources -------------------------------------------------------

struct IctOptions {
  int identities = 16;        // sampled from the PCA modes, N(0,1), fixed seed
  int identity_modes = 40;    // how many of the 100 PCA modes the samples use
  uint32_t seed = 2011;
  int target_vertices = 2000; // decimation target (landmarks and lip loop kept)
};
// ICT Face Model Light (../shared/face-data/ict): 16 identities × 5 expressions
// × 5 visemes from its PCA identities and blendshapes. Never commit the result.
ScanSet build_ict_scan_set(const std::string& ict_dir, const IctOptions& options = {});

// MediaPipe's 468-vertex canonical mesh from the npm package @mediapipe/face_mesh
// (folder holding face_mesh_solution_packed_assets{.data,_loader.js} and
// face_mesh.js), deformed by the project's own parametric identity, expression
// and viseme shapes (see default_source.cpp). Works on a fresh machine.
ScanSet build_default_scan_set(const std::string& mediapipe_dir);

// Closes holes (eyes, mouth) with fan centres, finds the outer boundary loop,
// orders the inner-lip loop and derives the named regions from the landmarks.
// Shared by both sources; `scans` must already hold triangles and landmarks.
// `inner_lip_hint`: the inner-lip vertices when the mouth is not a hole (may be empty).
void annotate(ScanSet& scans, const std::vector<int32_t>& inner_lip_hint);

}  // namespace facebooth
