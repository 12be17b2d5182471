// facebooth parse: what each pixel of a face's neighbourhood is — skin,
// brows, eyes, lips, mouth interior, hair, facial hair, glasses, another
// occluder (a hand) or background — in a source take or a target clip, so
// the seam and the composite keep hair, glasses and hands where they belong.
//
// Takes: per frame a FaceInput — the BGR frame, its 68 landmarks and/or the
//   tracked mesh's projected vertices (align's target_xy / Track::vertices_2d
//   with `visible`) — and ONE ParseModel per clip, made first by
//   build_parse_model() from a few frames of that clip (~5–10 spread over it:
//   it learns this person's colours and whether they wear glasses).
// Guarantees:
//   - Everything happens on a face-attached canvas: the frame resampled by the
//     similarity that puts the eye centres at (∓0.5, 0) in units of the
//     inter-ocular distance (IOD), u to the image's right, v down, covering
//     u ∈ [−2, 2], v ∈ [−2.3, 2.6] at `pixels_per_iod` (pyramid-reduced first
//     when the face is larger, so thin rims are not aliased away). So the cost
//     is the same at any frame size and a label keeps its place on the face
//     from one frame to the next.
//   - Geometry from the landmarks: eyes (36–41, 42–47), lips (48–59 less
//     60–67), mouth interior (60–67, where open); brows = the non-skin pixels
//     of a band along 17–26; lashes and liner next to the eyes are eyes, the
//     nostrils skin; the face region = the visible, front-facing mesh
//     triangles (or,
//     landmarks only, the jaw line closed half an IOD above the brows).
//   - Colour from the clip's model: smoothed 3-D CIE Lab histograms of its
//     skin (cheeks and nose, robustly trimmed), hair (the non-skin pixels of a
//     band above the face region), facial hair (the non-skin pixels between
//     nose and upper lip and on the chin, when they are a good part of them),
//     brows (the darker non-skin pixels of the brow band) and background
//     (the canvas' far corners, less what looks like hair). A
//     pixel takes the likeliest class its place allows (hair anywhere above
//     the mouth or outside the face, facial hair below the nose, skin inside
//     the face or on the neck); inside the face, one that none of the clip's
//     colours explains is an occluder if it is part of a sizeable blob.
//   - Glasses: thin dark or bright lines (morphological black/top-hat of
//     lightness) around the eyes, over the nose bridge and along the temples.
//     The model averages that ridge map over its frames on the canvas; a clip
//     has glasses when the bridge and temples ridge clearly above the cheeks;
//     then a pixel is glasses where both this frame's ridge and the clip's
//     average ridge are strong. Frames of one clip then agree on the rims.
//   - Hands: skin-coloured pixels outside the jaw line below the ears and
//     beside the chin (not the neck under it) that touch the face are an
//     occluder, grown into the face along colour edges (watershed, against
//     the face's own skin as the other marker).
//   - In time: FaceParser keeps the previous frame's canvas labels and gives
//     the label a pixel had there a bonus (`stickiness`) — hysteresis in face
//     coordinates. reset() (face lost) forgets them.
//   - FaceParse::labels is frame-sized CV_8U of FacePart values, Background
//     outside `box` (the canvas' footprint). vertex_labels (mesh given): per
//     vertex the majority label over a patch of ±0.03 IOD around it,
//     Background for an invisible vertex or one off the canvas.
// Cost (bench_parse, the busy shared 2-core machine, one thread): O(canvas)
//   per frame plus one warp of the frame's face box, so nearly independent of
//   the frame's size. 640 × 640 (d10 scaled): 7.0 ms a frame at the default
//   64 px/IOD (canvas 256 × 313), 3.2 ms at 32 px/IOD (d13 at 640 wide with
//   its glasses: 4.0 ms) — the live preview's setting; build_parse_model
//   from 8 frames 150–220 ms, once a clip.
// Errors: facebooth::Error "parse: <problem>" for an empty or non-BGR frame,
//   a mesh without its topology or of another vertex count, no landmarks and
//   no mesh, or a model built at another pixels_per_iod.
// Thread-safety: functions are pure; a FaceParser is one clip's state (one a
//   thread); a ParseModel is immutable once built and may be shared.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/model/model.h"

namespace facebooth {

enum class FacePart : uint8_t {
  Background = 0,
  Skin = 1,
  Brows = 2,
  Eyes = 3,
  Lips = 4,
  Mouth = 5,  // mouth interior: teeth, tongue, the dark of an open mouth
  Hair = 6,
  FacialHair = 7,
  Glasses = 8,
  Occluder = 9,  // anything else in front of the face (a hand, a phone)
};
inline constexpr int kFacePartCount = 10;
const char* part_name(FacePart p);
// BGR colour of each part in draw_parse().
cv::Vec3b part_colour(FacePart p);

// One face in one frame.
struct FaceInput {
  cv::Mat image;  // CV_8UC3 BGR
  std::optional<std::array<cv::Point2f, 68>> landmarks;  // nullopt: taken from the mesh (topology.landmarks)
  Eigen::Matrix2Xf xy;           // 2 × K projected mesh vertices, pixels; empty = no mesh
  std::vector<uint8_t> visible;  // K flags (align_frame's); empty = all visible
};

struct ParseOptions {
  double pixels_per_iod = 64;  // canvas resolution; 32 for a live preview
  double stickiness = 1.0;     // log-likelihood bonus for the label a pixel had in the previous frame
  double glasses_min_score = 2.0;  // bridge + temples ridge over the cheeks' for "wears glasses"
  double occluder_min_area = 0.02;  // IOD², the smallest blob of unexplained colour that is an occluder
  bool hands = true;                // look for skin-coloured occluders (hands) reaching in from outside
};

// A smoothed histogram of CIE Lab colours (8-bit Lab, 16 × 32 × 32 bins),
// stored as log densities.
struct ColourModel {
  static constexpr int kL = 16, kA = 32, kB = 32;
  std::vector<float> log_density;  // kL·kA·kB; empty = no model
  float floor = 0;                 // log density below which a colour is "not this class" (1st percentile of its samples)
  float typical = 0;               // median log density of its samples
  int samples = 0;
  cv::Vec3f median{0, 0, 0};  // Lab median of the samples
  bool empty() const { return log_density.empty(); }
  float operator()(const cv::Vec3b& lab) const {
    return log_density[(lab[0] >> 4) * kA * kB + (lab[1] >> 3) * kB + (lab[2] >> 3)];
  }
};

// What a clip's face looks like.
struct ParseModel {
  double pixels_per_iod = 0;  // of the canvas it was made on
  int frames = 0;             // frames it was made from
  ColourModel skin, hair, facial_hair, brows, background;
  ColourModel skin_shaded;  // the skin's chroma at any lightness (its histogram smoothed flat along L): shadows, highlights
  bool glasses = false;
  // Per brow (0: the face's right, landmarks 17–21; 1: its left, 22–26):
  // the clip's hair lies over it — over the forehead just above the brow in
  // most of the model's frames (a fringe down to the brows). What the brow
  // band shows there is mostly the fringe's tips: the parse calls it hair.
  std::array<bool, 2> brows_under_hair{false, false};
  std::array<double, 2> hair_above_brows{0, 0};  // the share of hair just above each brow, mean of the model's frames
  double glasses_score = 0;  // (bridge + temples) ridge / cheeks ridge, averaged over the frames
  cv::Mat glasses_ridge;     // CV_32F canvas-sized mean ridge (lightness levels)
  bool empty() const { return frames == 0; }
};

struct FaceParse {
  cv::Mat labels;  // CV_8U frame-sized FacePart values (Background outside box)
  cv::Rect box;    // the parsed neighbourhood (the canvas' footprint in the frame)
  std::vector<uint8_t> vertex_labels;  // K FacePart values (mesh given), else empty
  double iod_px = 0;                   // the face's inter-ocular distance in the frame
  std::array<bool, 2> brows_under_hair{false, false};  // the model's (a brow under a fringe: no Brows label on it)
  bool valid = false;                  // false: no face (labels all Background)
};

// The model of a clip from some of its faces (at least one). topology: the
// mesh's, when the inputs carry a mesh (nullptr otherwise).
ParseModel build_parse_model(const std::vector<FaceInput>& faces, const Topology* topology,
                             const ParseOptions& options = {});

// One clip's parser, frame after frame, in order.
class FaceParser {
 public:
  // topology: must outlive the parser; nullptr when inputs carry no mesh.
  FaceParser(ParseModel model, const Topology* topology, ParseOptions options = {});
  FaceParse parse(const FaceInput& face);  // throws Error "parse: …"
  FaceParse no_face(cv::Size frame_size);  // a frame without a face: all Background, and reset()
  void reset();                            // the face was lost: forget the previous frame's labels
  const ParseModel& model() const { return model_; }

 private:
  ParseModel model_;
  const Topology* topology_;
  ParseOptions options_;
  cv::Mat previous_;  // canvas labels of the previous frame, empty after reset()
};

// One frame on its own (no temporal bonus): FaceParser(model, topology, options).parse(face).
FaceParse parse_face(const ParseModel& model, const Topology* topology, const FaceInput& face,
                     const ParseOptions& options = {});

// The frame pixels parse_face() reads for `face` at `options`' resolution:
// the canvas' footprint and 4 px round it, not clipped to the frame. A crop
// of the frame that holds this box (its landmarks and mesh moved with it)
// parses as the whole frame does. Throws as parse_face() does for eyes
// under 4 px apart.
cv::Rect parse_footprint(const FaceInput& face, const Topology* topology, const ParseOptions& options = {});

// Per colour (BGR, 0–255: robust vertex colours, say): 1 where the clip's
// skin (at any lightness its shaded model allows) explains it at least as
// well as its hair and its background do — the colours alone, no place on
// the face. A blond fringe over a forehead is hair here although a
// skin-like test of lightness and chroma passes it. Empty model: all 1.
std::vector<uint8_t> skin_coloured(const ParseModel& model, const std::vector<cv::Vec3f>& bgr);

// For people (--debug): the frame with each labelled pixel tinted by
// part_colour (50 %), skin left as it is, and a legend.
cv::Mat draw_parse(const cv::Mat& frame, const FaceParse& parse);
// draw_parse written as PNG (Error "parse: <path>: …" when it cannot be written).
void write_parse_png(const std::string& path, const cv::Mat& frame, const FaceParse& parse);

// Share of the pixels of `region` (CV_8U, frame-sized, ≠ 0) that carry one of `parts`.
double part_fraction(const FaceParse& parse, const cv::Mat& region, const std::vector<FacePart>& parts);

// ---------------------------------------------------------------------------
// What the composite asks of a parse: which of the source stays out of the
// target, which of the target stays in front of the new face. Pure; O(box).

// The line through both eye centres (landmarks 36–41, 42–47 of the mesh) in a frame.
struct EyeLine {
  cv::Point2f point, up;  // a point on it; the unit normal towards the forehead
  bool above(cv::Point2f p) const { return (p - point).dot(up) > 0; }
};
EyeLine eye_line(const Topology& topology, const Eigen::Matrix2Xf& xy);
// CV_8U: what of a source may not enter the target — its occluders anywhere,
// its hair above the eye line (where a fringe or a temple's hair lies), and
// below the line the strands that hang from there: the hair left by an
// opening kStrandWidth eye distances wide, in the pieces that come within
// kStrandReach eye distances of the line (long hair down a cheek). Other
// "hair" below the line is mostly the dark rim of the aligned face (thinner)
// or a shadowed jaw (lower, alone) the parse misreads, and stays.
// O(the hair's box): the opening and the labelling run on cells of
// ⌊0.02 IOD⌋ px (≈ 0.6 canvas px of the parse), grown back by one.
constexpr double kStrandWidth = 0.08, kStrandReach = 0.15;
cv::Mat foreign_mask(const FaceParse& parse, const EyeLine& eyes);
// The same with the hanging strands given: foreign_mask(parse, eyes) is
// foreign_mask(parse, eyes, hanging_strands(parse, eyes)); pass what
// fill_strands() left of them (empty: none).
cv::Mat foreign_mask(const FaceParse& parse, const EyeLine& eyes, const cv::Mat& strands);
// CV_8U, 255 on the hair below the eye line that hangs from above it (the
// rule above) with the hair it runs on into up to kStrandTaper eye distances
// on (a strand's tapering end, thinner than the opening), nothing above the
// line.
constexpr double kStrandTaper = 0.15;
cv::Mat hanging_strands(const FaceParse& parse, const EyeLine& eyes);
// Paints the hanging strands of `image` (the parsed frame: an aligned
// source) over from the face's skin around them, so a strand down a cheek
// neither enters the target nor leaves a hole the target's own cheek shows
// through (a different face's fold, stubble, blush in the middle of the new
// one). Only the strands inside the face, kStrandInside eye distances from
// the edge of what is drawn (coverage ≠ 0; empty: all): along the outline
// the hair is the face's edge. With the strand's dark edge, which the coarse
// parse reads as skin: the skin darker than kStrandDark of the skin around
// it (σ 0.15 IOD), reached across such skin within kStrandDarkReach, and a
// rim of kStrandEdge over skin and hair; never within 0.04 IOD of an eye, a
// brow or the lips. The colour comes from the Skin pixels off it all (Telea
// inpainting on cells of ⌊0.02 IOD⌋ px: the fill is smooth skin), faded in
// over a cell. `strands` keeps what was not painted (still foreign: pass it
// to foreign_mask). Returns the pixels painted (0: nothing to paint, or no
// skin to paint from). O(the strands' box).
constexpr double kStrandEdge = 0.02, kStrandDark = 0.9, kStrandDarkReach = 0.12, kStrandInside = 0.06;
int64_t fill_strands(cv::Mat& image, const FaceParse& parse, cv::Mat& strands, const cv::Mat& coverage);
// K flags: the vertices (xy, 2 × K frame pixels) the parse calls an occluder,
// or hair that is foreign: above the eye line, or on `foreign`
// (foreign_mask()'s, a hanging strand). parse.vertex_labels must be K.
std::vector<uint8_t> foreign_vertices(const FaceParse& parse, const EyeLine& eyes, const cv::Mat& foreign,
                                      const Eigen::Matrix2Xf& xy);
// `mask` (CV_8U, 0 / 255) with its outline smoothed: a Gaussian of σ =
// sigma_px, then 255 where it reaches `level` (of 1). The parse's labels come
// in steps of its canvas' pixels (overlay_target_front: the target's hair
// down the new face's side came back as a staircase); steps and notches
// narrower than about 2σ go and corners round.
// Below ½ the level grows a straight edge by σ·Φ⁻¹(1 − level) (0.67σ at ¼);
// a strand much thinner than σ, or a sharp corner's tip, may still go.
// O(the mask's box).
cv::Mat smooth_outline(const cv::Mat& mask, double sigma_px, double level);
// What of the target stays in front of the new face: its glasses, hands, hair over the face, its beard.
bool stays_in_front(FacePart p);
// CV_8U, 255 where the parse's label passes `which` (labels_where: of any label image or part of one).
cv::Mat part_mask(const FaceParse& parse, bool (*which)(FacePart));
cv::Mat labels_where(const cv::Mat& labels, bool (*which)(FacePart));
// Where a face's brows lie, never taken out of the composite: a dark
// brow's upper edge can read as hair, and taking it out would let the
// target's brow show through (a ghost brow). With the face's parse (of the
// same frame size): its Brows pixels grown 0.05 IOD (the parse's band
// follows a raised brow and ends at the brow's outer points, so the hair
// over a temple beside a brow's tail stays out). Without: the brow
// landmarks' vertices of xy (its projected mesh, e.g. align's target_xy),
// lifted 0.05 IOD, drawn 0.2 IOD thick.
cv::Mat brow_guard(const Topology& topology, const Eigen::Matrix2Xf& xy, double iod_px, cv::Size size,
                   const FaceParse* parse = nullptr);
// The parse's labels with its glasses reduced to their lines (the rims, the
// lens edges: pixels more than half a thin line, as overlay_target_front
// weighs them), the rest of the glasses label Skin: what a kept-rims figure counts.
cv::Mat rim_labels(const FaceParse& parse, const cv::Mat& target);
// The target's front parts inside `region` put back over `out` (a pixel
// grown, edges softened over 3×3) — but its hair within 0.12 IOD of its own
// Eyes pixels (a liner's wing, a lashes' corner read as hair); returns their
// pixel count (before growing).
int64_t overlay_target_front(cv::Mat& out, const cv::Mat& target, const cv::Mat& region, const FaceParse& parse);
// The target's facial hair inside `region` put back over the new face, so a
// bearded target keeps his beard instead of a clean-shaven patch ringed by
// it: its FacialHair pixels less the new face's lips (the outer lip
// landmarks of xy — the aligned source's projected mesh, align's
// target_xy — grown 0.04 IOD), specks opened away, faded in over ~0.03 IOD.
// Returns the pixels put back. O(the face box).
int64_t overlay_target_beard(cv::Mat& out, const cv::Mat& target, const cv::Mat& region, const FaceParse& parse,
                             const Topology& topology, const Eigen::Matrix2Xf& xy);
// The target's own brows where they show beside the new face — its Brows
// pixels outside `region` but within 0.3 IOD of it (a brow's tail past the
// seam, a brow lower than the source's), specks opened away — painted over
// from the skin around them (Telea inpainting of the label grown 2 px):
// the source's brows are the face's only brows. With the target and the
// blend's inward feather (BlendOptions::feather_px): a brow under the
// feather's ramp, where the result still mixes in the target, loses the
// target's share there too (α as blend_frame()'s: blend.h feather_steps()) (the target without its brows takes its place
// in the mix), so no dark smudge is left inside the seam. Returns the
// pixels found. O(the face box).
//
// With `sides`: a brow of the target on a side where the source's brow lies
// under its fringe (BrowSides) is left: it is the face's brow there.
struct BrowSides;
int64_t erase_target_brows(cv::Mat& out, const cv::Mat& region, const FaceParse& parse,
                           const BrowSides* sides = nullptr, const cv::Mat& target = cv::Mat(), float feather_px = 0);
// What sticks out of a target's eye the new face replaces — its lashes, a
// liner's wing past the eye's corner: the Eyes pixels outside the opaque
// part of `region` (the region less the feather, as erase_target_brows) of
// an Eyes component at least half under it, painted over the same way. An
// eye mostly outside the region (a turned head's far eye) is left. Returns
// the pixels found. O(the eyes' box).
int64_t erase_target_eye_fringes(cv::Mat& out, const cv::Mat& region, const FaceParse& parse,
                                 const cv::Mat& target = cv::Mat(), float feather_px = 0);
// Which brow a pixel of a frame is nearer, on a face's projected mesh
// (align's target_xy), and whether the source's brow there lies under its
// fringe (ParseModel::brows_under_hair of the source's model).
struct BrowSides {
  cv::Point2f mid, across;  // between landmarks 21 and 22; from 21 towards 22
  std::array<bool, 2> source_under_hair{false, false};
  int side(cv::Point2f p) const { return (p - mid).dot(across) < 0 ? 0 : 1; }
  bool any() const { return source_under_hair[0] || source_under_hair[1]; }
};
BrowSides brow_sides(const Topology& topology, const Eigen::Matrix2Xf& xy, const std::array<bool, 2>& source_under_hair);
// Where the source's brow lies under its fringe, the target's brow on that
// side comes back over the new face (its Brows pixels inside `region`, a
// pixel grown, edges softened over 3×3): a face keeps a brow there, the
// target's, never the fringe's tips. Returns the pixels put back. O(the face box).
int64_t overlay_target_brows(cv::Mat& out, const cv::Mat& target, const cv::Mat& region, const FaceParse& parse,
                             const BrowSides& sides);

}  // namespace facebooth
