// facebooth quality, parse figures: faults of a composite of two people
// that a colour histogram cannot see, read with the face parse
// (pipeline/parse) of both clips — the source's hair pasted onto the
// target's skin, the target's glasses or hand half gone, the target's brows
// showing beside the new face's or no brows at all, isolated specks.
//
// Takes: a result frame, the target frame it was composited into with that
//   frame's parse labels (FaceParse::labels by the target clip's model),
//   the face region (CV_8U, ≠ 0: where the composite may differ from the
//   target, e.g. face_region_mask()), the target's 68 landmarks, and from
//   the source: its HairMap and ParseModel. ParseMeter streams them: some
//   source faces first (its hair map, its brows' contrast), then each result
//   frame beside its target frame (parsed there, in order).
// Guarantees (each figure per result frame; the meter keeps mean and worst):
//   - source hair: of the target-Skin pixels of the region (less the skin's
//     1-px edge, the eyes and 0.2 IOD around them), those the composite
//     changed (some BGR channel > 12 levels off the target) where the
//     source's face has hair (HairMap share ≥ 0.25 at the target's eyes) and
//     that look like it: nearer (CIE Lab) the result's own colour where the
//     source's hair lies (share ≥ 0.5) than the result's new skin (share <
//     0.1), the two ≥ 6 levels apart. A colour transfer and a membrane move
//     the pasted hair as they move the skin, so the result's own two colours
//     are compared, not the source's (her grey fringe on pale skin came out
//     beige, no longer the colour of her hair). fraction = pixels / the
//     target-skin pixels looked at; 0 when the source has no hair on its
//     face or none of it changed the result.
//   - occluders kept: of the target's glasses-line (rim_labels()) and other
//     occluder pixels of the region, the share the result shows within
//     `tolerance` levels of the target; worst_side: the smaller share of
//     the halves left and right of their median column. NaN without them
//     (the meter: fewer than max(50, 0.02 IOD²) pixels).
//   - brows: presence = the result's brow_contrast() (at the target's
//     landmarks and labels) over the weaker of the source's own (the median
//     over its faces) and the target frame's: ≪ 1 = brows missing, pale or
//     patchy (weaker than either face shows them). target_showing = for each side, the share of
//     the target's dark brow pixels (labelled Brows, ≥ 8 L levels below the
//     skin around them) the result shows unchanged (every channel within 6
//     levels of the target) less the same share of the target's skin within
//     0.25 IOD around them on the eyes' side of the brow line; the larger
//     side. ≈ 0 for a clean composite (the new brows differ from the
//     target's as much as the new skin does) and for the same person (all
//     unchanged); → 1 where the target's brow shows beside a new face (a
//     doubled brow). A target brow blended under the new one, not kept pixel
//     for pixel, is not seen.
//   - specks: in the skin zone (speck_zone(): target Skin less 2 px, away
//     from the eyes, nostrils and mouth), blobs of ≤ `max_area` pixels
//     (8-connected) where the result is > `contrast` levels off its 5 × 5
//     median (some channel), the target at the same pixel is not (≤
//     contrast / 2: not the target's own mole or pore), and no class of
//     either clip's model explains the colour (each below its floor); and
//     isolated: the 8-connected set of zone pixels > contrast / 2 off their
//     median that holds the blob is at most kSpeckLineFactor × max_area
//     pixels (a rim of the source's glasses, whose colour the models
//     explain in parts, breaks into such blobs along its line).
//   - skin cast: skin_cast() over the specks' zone (below).
//   `marks` (optional, CV_8U frame-sized, set to 255): the pixels counted.
// Cost: O(face box) a frame (distance transforms for every grown mask, a
//   5 × 5 median); ParseMeter adds one FaceParser::parse of the target frame
//   (3–7 ms). Measured: bench_parse_figures --cost, docs/benchmarks.md.
// Errors: facebooth::Error "quality: <figure>: <problem>" for mismatched
//   sizes or types.
// Thread-safety: the functions are pure; a ParseMeter is one stream's state.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/parse/parse.h"

namespace facebooth {

// Where a face has hair on and around it, in face coordinates (u along the
// eye line, v down it, in eye distances, the eye centres at (∓0.5, 0); as
// the parse's canvas): per cell of 0.05 IOD over u ∈ [−2, 2), v ∈ [−2.5, 1),
// the share of the added faces' pixels the parse labelled Hair (outside a
// band 0.3 IOD wide along the brow landmarks, lifted 0.05 IOD). A fringe
// keeps its place on the face while she talks, so the share says where the
// source's hair lies in any of its frames, or in a result, at the target's eyes.
class HairMap {
 public:
  void add(const cv::Mat& labels, cv::Rect box, const std::array<cv::Point2f, 68>& landmarks);
  bool empty() const { return faces_ == 0; }
  // The share at a frame pixel of a face with these landmarks (0 off the map).
  struct Frame {
    cv::Point2f mid, along, up;
    float iod = 0;
  };
  static Frame frame_of(const std::array<cv::Point2f, 68>& landmarks);
  float share(const Frame& f, cv::Point2f p) const;

 private:
  static constexpr int kU = 80, kV = 70;
  std::vector<float> hair_ = std::vector<float>(kU * kV, 0.0f), all_ = std::vector<float>(kU * kV, 0.0f);
  int faces_ = 0;
};

struct PartCount {
  int64_t pixels = 0;
  double fraction = 0;
};
PartCount source_hair_in_skin(const cv::Mat& result, const cv::Mat& target, const cv::Mat& target_labels,
                              const cv::Mat& region, const std::array<cv::Point2f, 68>& landmarks,
                              const HairMap& source_hair, cv::Mat* marks = nullptr);

struct OccluderKept {
  int64_t pixels = 0;
  double kept = std::numeric_limits<double>::quiet_NaN();
  double worst_side = std::numeric_limits<double>::quiet_NaN();
};
OccluderKept occluder_kept(const cv::Mat& result, const cv::Mat& target, const cv::Mat& target_labels,
                           const cv::Mat& region, const std::vector<FacePart>& parts = {FacePart::Glasses, FacePart::Occluder},
                           int tolerance = 24, cv::Mat* marks = nullptr);

// How strongly brows show, in CIE L levels (8-bit): `brows` = the median
// lightness of the skin beside the brows (labels Skin within 0.3 IOD of the
// band along landmarks 17–26, above the eyes) less the 20th percentile
// lightness in that band; `above` = the same skin's median less the 20th
// percentile of the band 0.2–0.45 IOD above it. NaN without skin or band pixels.
struct BrowPresence {
  double brows = std::numeric_limits<double>::quiet_NaN();
  double above = std::numeric_limits<double>::quiet_NaN();
};
BrowPresence brow_presence(const cv::Mat& image, const std::array<cv::Point2f, 68>& landmarks, const cv::Mat& labels);

// How dark the brows are against the skin, as a share of its lightness,
// the weaker side: each side's brow span (landmarks 17–21, 22–26) cut into 8
// strips across the eye line; in each, from 0.1 IOD above the eye's top to
// 0.45 IOD above the brow line (a raised brow stays in it), the 10th
// percentile lightness of the pixels labelled Skin or Brows against the
// median of the Skin ones of the whole side; a side's contrast = the median
// of its strips' (a patchy brow loses strips), 1 − dark / skin. NaN without
// enough skin.
double brow_contrast(const cv::Mat& image, const std::array<cv::Point2f, 68>& landmarks, const cv::Mat& labels);

// The target's brows shown unchanged beside a changed face (target_showing above); NaN without brow pixels.
// `own_sides`: the sides (0: landmarks 17–21, 1: 22–26) where the target's
// brow is the face's brow by design (the source's lies under its fringe,
// ParseModel::brows_under_hair): not judged.
double target_brows_showing(const cv::Mat& result, const cv::Mat& target, const std::array<cv::Point2f, 68>& landmarks,
                            const cv::Mat& target_labels, cv::Mat* marks = nullptr,
                            const std::array<bool, 2>& own_sides = {false, false});

// The skin zone the specks are looked for in: target Skin inside `region`
// less 2 px, less the eyes and the mouth (landmarks 36–47, 48–59) grown by
// 0.2 IOD, 0.35 IOD about each eye centre (a source's eyes opened wider) and the nostrils (0.15 IOD about the nose's base, 31–35): the new
// face's own small dark features need not lie where the target's were.
// With `source_glasses` (the source's parse model: it wears glasses) also
// less the bridge and the nose pads: 0.3 IOD either side of the eyes'
// midpoint, from 0.2 IOD above their line to 0.45 IOD below.
cv::Mat speck_zone(const cv::Mat& target_labels, const cv::Mat& region, const std::array<cv::Point2f, 68>& landmarks,
                   bool source_glasses = false);
struct Specks {
  int64_t specks = 0;
  int64_t pixels = 0;
};
constexpr int kSpeckLineFactor = 4;
Specks count_specks(const cv::Mat& result, const cv::Mat& target, const cv::Mat& zone, const ParseModel& source,
                    const ParseModel& target_model, int contrast = 24, int max_area = 16, cv::Mat* marks = nullptr);

// The target's own face showing through the new one — a hole or a notch
// the seam cut into it, where the target's nose tip, moustache or stubble
// shows (the source's hair kept out leaves such a hole above the eyes by
// design, where the zone is the target's hair, not its skin): of the
// `zone` (speck_zone()) 0.3 IOD or more inside `region` and below 0.25 IOD
// above the eye line (the forehead is the seam's to choose), in patches
// (opened by a disc of 0.04 IOD), the pixels where
// the result is the target pixel for pixel — its fine texture (lightness
// less a σ 0.03 IOD blur) correlates ≥ 0.8 with the target's over σ 0.06
// IOD, where the target has texture (≥ 1.5 levels), and every channel is
// within 8 levels. A colour-matched new skin has the target's colour but
// not its texture. fraction = pixels / the inside's pixels. For one person
// in both clips the target's face matches wherever the new one does:
// evaluate_result() leaves it unjudged (frames 0, NaN) when the clips'
// reference faces are nearer than kSamePersonDistance.
PartCount target_face_inside(const cv::Mat& result, const cv::Mat& target, const cv::Mat& zone, const cv::Mat& region,
                             const std::array<cv::Point2f, 68>& landmarks, cv::Mat* marks = nullptr);

// The new skin's colour cast, in CIE a*b* units (8-bit Lab, unscaled): the
// median a*, b* of the result over `zone` (speck_zone()) against the two
// faces' tones over the same skin — the target frame's own median there,
// and the source's (its model's skin median, moved by what the zone differs
// from the target's model: a forehead and a chin are less red than the
// cheeks the models are made from) — as its distance from the segment
// between them. A colour transfer lands on or near it (the source's tone,
// the target's, or between them); a grey-green or pink cast lies off it.
// NaN with fewer than kMinCastPixels zone pixels or without both skin models.
constexpr int64_t kMinCastPixels = 200;
double skin_cast(const cv::Mat& result, const cv::Mat& target, const cv::Mat& zone, const ParseModel& source,
                 const ParseModel& target_model);

// A figure over a result: mean and worst over the frames it was measured on.
struct FigureStat {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  int64_t frames = 0;         // frames measured (a finite value)
  double mean = kNaN, worst = kNaN;
  int64_t worst_frame = -1;   // result frame
  int64_t faulty_frames = 0;  // frames past the figure's fault level (ParseFigures)
};

// The parse figures of a whole result, with the levels that call a frame
// faulty (measured on the shared clips: docs/benchmarks.md, bench_quality).
struct ParseFigures {
  static constexpr double kHairFault = 0.05;       // source_hair.fraction above: hair pasted on the skin
  static constexpr double kKeptFault = 0.5;        // occluder worst side below: a rim half gone
  static constexpr double kPresenceFault = 0.5;    // brow presence below: brows missing or pale
  static constexpr double kShowingFault = 0.35;    // target brows showing above: a doubled brow
  static constexpr int64_t kSpecksFault = 3;       // specks in a frame at or above
  static constexpr double kInsideFault = 0.02;     // target_inside fraction above: the target's face through a hole
  static constexpr double kCastFault = 4;          // skin_cast above (a*b* units): the new skin off both faces' tones
  static constexpr double kSamePersonDistance = 0.6;  // reference faces nearer (dlib's threshold): target_inside not judged
  static constexpr int64_t kMinOccluderPixels = 50;  // fewer target rim/occluder pixels (or 0.02 IOD²): not judged
  bool available = false;
  std::string note;            // why not, when !available
  bool target_glasses = false;  // the target's parse model found glasses
  double source_brows = std::numeric_limits<double>::quiet_NaN();  // the source's brow_contrast()
  FigureStat source_hair;      // fraction; worst = max
  int64_t source_hair_max_px = 0;
  FigureStat occluder_kept;    // kept share; worst = min
  FigureStat occluder_worst_side;  // worst = min
  FigureStat brow_presence;    // result / source contrast; worst = min
  FigureStat brows_showing;    // target_showing; worst = max
  FigureStat specks;           // blobs a frame; worst = max
  int64_t specks_total = 0;
  FigureStat target_inside;    // fraction; worst = max
  FigureStat skin_cast;        // a*b* units; worst = max
  // Per measured result frame (the figures as the meter saw them), for benches.
  struct Frame {
    int64_t index = 0;
    double source_hair = 0;
    int64_t source_hair_px = 0;
    double occluder_kept = std::numeric_limits<double>::quiet_NaN(), occluder_worst_side = std::numeric_limits<double>::quiet_NaN();
    double brow_presence = std::numeric_limits<double>::quiet_NaN(), brows_showing = std::numeric_limits<double>::quiet_NaN();
    int64_t specks = 0;
    double target_inside = 0;
    double skin_cast = std::numeric_limits<double>::quiet_NaN();
  };
  std::vector<Frame> per_frame;
};

// The parse figures over a stream of result frames.
class ParseMeter {
 public:
  // topology: the tracked mesh's (must outlive the meter). target_options:
  // the resolution the target is parsed at (64 px/IOD for glasses).
  // draw: keep a drawing of each figure's worst frame (drawings()).
  ParseMeter(ParseModel source, ParseModel target, const Topology* topology, ParseOptions source_options,
             ParseOptions target_options, bool draw);
  // A source face (its frame, landmarks, mesh): parsed, its hair and brow contrast kept.
  void add_source(const FaceInput& face);
  // Result frame `index` composited into `target` (its frame, landmarks and
  // mesh), `region` its face region. Parses the target frame (in order:
  // call target_lost() where its face is not tracked).
  void add_result(int64_t index, const cv::Mat& result, const FaceInput& target, const cv::Mat& region);
  void target_lost() { target_parser_.reset(); }
  ParseFigures finish() const;
  // The worst frames drawn: kind ("source_hair", "occluders", "brows_missing",
  // "brows_showing", "specks", "target_inside", "skin_cast": the zone judged) → (frame, the result with the counted pixels marked).
  const std::map<std::string, std::pair<int64_t, cv::Mat>>& drawings() const { return drawn_; }

 private:
  void keep_drawing(const std::string& kind, int64_t index, const cv::Mat& result, const cv::Mat& marks,
                    const cv::Scalar& colour, const cv::Mat& region);
  FaceParser source_parser_, target_parser_;
  HairMap source_hair_;
  bool draw_;
  std::vector<double> source_brows_;
  double source_brows_median_ = std::numeric_limits<double>::quiet_NaN();  // once the results begin
  std::vector<ParseFigures::Frame> frames_;
  std::map<std::string, std::pair<int64_t, cv::Mat>> drawn_;
  std::map<std::string, double> drawn_value_;
};

}  // namespace facebooth
