// evaluate_result (quality.h): a result video against its tracked clips,
// streamed — the source once for its colours and reference descriptors, then
// the target and the result in lockstep.
#include <algorithm>
#include <climits>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/align/align.h"
#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/media/media.h"
#include "pipeline/quality/quality.h"
#include "pipeline/seam/seam.h"

namespace facebooth {

namespace {

namespace fs = std::filesystem;

// Frames of a clip, from memory or decoded one at a time.
class ClipFrames {
 public:
  explicit ClipFrames(const QualityClip& c) : c_(c) {
    if (!c.track) throw Error(c.video, "quality: no track given");
    if (!c.frames || c.frames->empty()) reader_ = std::make_unique<VideoReader>(c.video);
  }
  bool next(cv::Mat& out) {
    if (reader_) {
      Frame f;
      if (!reader_->read(f)) return false;
      out = f.image;
    } else {
      if (i_ >= c_.frames->size()) return false;
      out = (*c_.frames)[i_].image;
    }
    ++i_;
    return true;
  }

 private:
  const QualityClip& c_;
  std::unique_ptr<VideoReader> reader_;
  size_t i_ = 0;
};

FaceFrame face_of(const FaceModel& model, const Track& track, const std::vector<uint8_t>& face, size_t t,
                  const cv::Mat& image) {
  FaceFrame f;
  f.image = image;
  if (t < track.frames.size() && track.frames[t].tracked) {
    f.mask = seam_mask(model.topology(), track.vertices_2d(model, t), face, image.size());
    f.landmarks = track.frames[t].landmarks.pt;
  }
  return f;
}

void check_size(const std::string& video, const cv::Mat& result, const cv::Mat& target) {
  if (result.size() != target.size())
    throw Error(video, "is " + std::to_string(result.cols) + "×" + std::to_string(result.rows) + ", the target " +
                           std::to_string(target.cols) + "×" + std::to_string(target.rows));
}

// A tracked frame as the parse takes it; `crop`: only the face's
// neighbourhood (±3 eye distances around the eyes' midpoint, more than the
// parse's canvas), copied, so a few kept faces cost little memory.
FaceInput face_input(const FaceModel& model, const Track& track, size_t t, const cv::Mat& image, bool crop) {
  FaceInput in;
  in.image = image;
  in.xy = track.vertices_2d(model, t);
  std::array<cv::Point2f, 68> lm = track.frames[t].landmarks.pt;
  if (crop) {
    cv::Point2f le(0, 0), re(0, 0);
    for (size_t i = 0; i < 6; ++i) le += lm[36 + i] / 6.0f, re += lm[42 + i] / 6.0f;
    const cv::Point2f c = (le + re) * 0.5f;
    const float r = 3.0f * std::max(4.0f, static_cast<float>(cv::norm(re - le)));
    const cv::Rect box = cv::Rect(cvFloor(c.x - r), cvFloor(c.y - r), cvCeil(2 * r), cvCeil(2 * r)) &
                         cv::Rect(0, 0, image.cols, image.rows);
    if (box.area() > 0) {
      in.image = image(box).clone();
      for (auto& p : lm) p -= cv::Point2f(static_cast<float>(box.x), static_cast<float>(box.y));
      in.xy.row(0).array() -= static_cast<float>(box.x);
      in.xy.row(1).array() -= static_cast<float>(box.y);
    }
  }
  in.landmarks = lm;
  return in;
}

constexpr int kParseModelFrames = 8;     // a clip's parse model from this many frames …
constexpr size_t kParseModelSpan = 90;   // … spread over its first this many tracked frames, as replay makes it
constexpr int kSourceBrowFaces = 16;     // source faces, spread over the clip, for its brows' contrast

std::vector<size_t> model_frames(const Track& track) {
  std::vector<size_t> tracked;
  for (size_t t = 0; t < track.frames.size() && tracked.size() < kParseModelSpan; ++t)
    if (track.frames[t].tracked) tracked.push_back(t);
  std::vector<size_t> pick;
  const size_t n = std::min<size_t>(kParseModelFrames, tracked.size());
  for (size_t i = 0; i < n; ++i) pick.push_back(tracked[i * tracked.size() / n]);
  return pick;
}

// The target's parse model, as replay makes it: at 32 px an eye distance,
// again at 64 when it finds glasses (their rims are a few pixels wide).
std::pair<ParseModel, ParseOptions> target_parse_model(const QualityClip& target, const FaceModel& model) {
  const std::vector<size_t> pick = model_frames(*target.track);
  std::vector<FaceInput> faces;
  ClipFrames frames(target);
  cv::Mat image;
  for (size_t t = 0, i = 0; i < pick.size() && frames.next(image); ++t)
    if (pick[i] == t) faces.push_back(face_input(model, *target.track, t, image, true)), ++i;
  ParseOptions o;
  o.pixels_per_iod = 32;
  if (faces.empty()) return {ParseModel{}, o};
  ParseModel m = build_parse_model(faces, &model.topology(), o);
  if (m.glasses) {
    o.pixels_per_iod = 64;
    m = build_parse_model(faces, &model.topology(), o);
  }
  return {std::move(m), o};
}

// eval --debug: the worst frames drawn (QualityMeter::draw), a second pass over the result.
void write_png(const std::string& dir, const std::string& kind, int64_t k, const cv::Mat& drawn) {
  std::vector<uchar> png;
  cv::imencode(".png", drawn, png);
  write_file_atomically((fs::path(dir) / (kind + "_" + std::to_string(k) + ".png")).string(),
                        std::string(png.begin(), png.end()));
}

void write_debug(const QualityReport& q, const QualityMeter& meter, const ParseMeter* parse,
                 const std::string& result_video, const QualityClip& target, const FaceModel& model,
                 const std::vector<uint8_t>& face, const std::vector<int>* result_to_target) {
  const std::string& dir = meter.options().debug_dir;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw Error(dir, "cannot create the debug folder (" + ec.message() + ")");
  if (parse)  // drawn as the frames went by
    for (const auto& [kind, drawn] : parse->drawings()) write_png(dir, kind, drawn.first, drawn.second);
  std::map<int64_t, std::vector<std::string>> wanted;
  if (q.artefacts_worst_frame >= 0) wanted[q.artefacts_worst_frame].push_back("artefacts");
  if (q.uncovered_worst_frame >= 0) wanted[q.uncovered_worst_frame].push_back("uncovered");
  if (q.seam_worst_frame >= 0) wanted[q.seam_worst_frame].push_back("seam");
  if (q.psnr_background_worst_frame >= 0) wanted[q.psnr_background_worst_frame].push_back("background");
  if (q.flicker_worst_frame >= 0) wanted[q.flicker_worst_frame].push_back("flicker");
  if (wanted.empty()) return;
  VideoReader result(result_video);
  ClipFrames frames(target);
  Frame f;
  cv::Mat image;
  for (int64_t k = 0; k <= wanted.rbegin()->first && result.read(f); ++k) {
    size_t t = static_cast<size_t>(k);
    if (result_to_target) {
      t = static_cast<size_t>((*result_to_target)[static_cast<size_t>(k)]);
      image = (*target.frames)[t].image;
    } else if (!frames.next(image)) {
      break;
    }
    const auto it = wanted.find(k);
    if (it == wanted.end()) continue;
    const cv::Mat drawn = meter.draw(f.image, face_of(model, *target.track, face, t, image));
    for (const std::string& kind : it->second) write_png(dir, kind, k, drawn);
  }
}

void progress(const QualityOptions& o, size_t done, size_t of) {
  if (o.on_progress) o.on_progress(std::min(1.0, static_cast<double>(done + 1) / static_cast<double>(std::max<size_t>(1, of))));
}

}  // namespace

std::vector<size_t> reference_frames(const Track& track, int count) {
  std::vector<size_t> tracked;
  for (size_t t = 0; t < track.frames.size(); ++t)
    if (track.frames[t].tracked) tracked.push_back(t);
  if (count <= 0) return {};
  const size_t n = static_cast<size_t>(count);
  if (tracked.size() <= n) return tracked;
  std::vector<size_t> out;
  for (size_t k = 0; k < n; ++k) out.push_back(tracked[(2 * k + 1) * tracked.size() / (2 * n)]);  // centres of n equal parts
  return out;
}

std::optional<FaceDescriptor> reference_descriptor(const QualityClip& clip, const FaceDescriptorNet& net, int count) {
  const std::vector<size_t> refs = reference_frames(*clip.track, count);
  if (refs.empty()) return std::nullopt;
  std::vector<FaceDescriptor> ds;
  ClipFrames frames(clip);
  cv::Mat image;
  for (size_t t = 0, r = 0; r < refs.size() && frames.next(image); ++t) {
    if (refs[r] != t) continue;
    ds.push_back(net.describe(image, clip.track->frames[t].landmarks.pt));
    ++r;
  }
  if (ds.empty()) return std::nullopt;
  return mean_descriptor(ds);
}

cv::Mat face_region_mask(const FaceModel& model, const Track& track, size_t t, cv::Size size) {
  return seam_mask(model.topology(), track.vertices_2d(model, t), region_mask(model.topology(), "face"), size);
}

QualityReport evaluate_result(const std::string& result_video, const QualityClip& target, const QualityClip* source,
                              const FaceModel& model, const FaceDescriptorNet* net, const QualityOptions& options,
                              const std::vector<int>* result_to_target) {
  const std::vector<uint8_t> face = region_mask(model.topology(), "face");
  QualityMeter meter(options, net);
  std::optional<ParseMeter> parse;
  std::string parse_note = !source ? "no source" : "not asked for";
  if (source) {
    ClipFrames frames(*source);
    if (source->reference) meter.add_source_reference(*source->reference);
    const std::vector<size_t> refs =
        source->reference ? std::vector<size_t>{} : reference_frames(*source->track, options.reference_frames);
    // The parse: the model's faces and the brows' faces, kept (cropped) as the source streams.
    const std::vector<size_t> seeds = options.parse ? model_frames(*source->track) : std::vector<size_t>{};
    const std::vector<size_t> brows = options.parse ? reference_frames(*source->track, kSourceBrowFaces) : std::vector<size_t>{};
    std::vector<FaceInput> seed_faces, brow_faces;
    cv::Mat image;
    for (size_t t = 0, r = 0, si = 0, bi = 0; frames.next(image); ++t) {
      const bool ref = r < refs.size() && refs[r] == t;
      r += ref;
      meter.add_source_face(face_of(model, *source->track, face, t, image), ref);
      if (si < seeds.size() && seeds[si] == t) seed_faces.push_back(face_input(model, *source->track, t, image, true)), ++si;
      if (bi < brows.size() && brows[bi] == t) brow_faces.push_back(face_input(model, *source->track, t, image, true)), ++bi;
    }
    if (options.parse) {
      // A parse that fails (a face it cannot read) leaves the other figures
      // standing: the parse figures say why they are missing.
      try {
        auto [tm, to] = target_parse_model(target, model);
        if (seed_faces.empty()) {
          parse_note = "no tracked source face";
        } else if (tm.empty()) {
          parse_note = "no tracked target face";
        } else {
          ParseOptions so;
          so.pixels_per_iod = 32;
          ParseModel sm = build_parse_model(seed_faces, &model.topology(), so);
          parse.emplace(std::move(sm), std::move(tm), &model.topology(), so, to, !options.debug_dir.empty());
          for (const FaceInput& f : brow_faces) parse->add_source(f);
        }
      } catch (const Error& e) {
        parse.reset();
        parse_note = e.what();
      }
    }
  }
  // The parse figures of result frame k, composited into target frame t.
  size_t last_parsed = SIZE_MAX;
  auto parse_result = [&](size_t k, size_t t, const cv::Mat& result, const FaceFrame& tf) {
    if (!parse) return;
    if (tf.mask.empty()) {
      parse->target_lost();
      return;
    }
    if (last_parsed == SIZE_MAX || t != last_parsed + 1) parse->target_lost();  // not the frame after: no bonus
    last_parsed = t;
    try {
      parse->add_result(static_cast<int64_t>(k), result, face_input(model, *target.track, t, tf.image, false), tf.mask);
    } catch (const Error& e) {
      parse.reset();
      parse_note = "result frame " + std::to_string(k) + ": " + e.what();
    }
  };
  auto finish = [&]() {
    QualityReport q = meter.finish();
    if (parse) q.parse = parse->finish();
    else q.parse.note = parse_note;
    // One person in both clips (a dub, a second take): the target's own face
    // shows wherever the new one matches it, by design.
    if (q.reference_distance < ParseFigures::kSamePersonDistance) q.parse.target_inside = FigureStat{};
    if (!options.debug_dir.empty())
      write_debug(q, meter, parse ? &*parse : nullptr, result_video, target, model, face, result_to_target);
    return q;
  };
  if (target.reference) meter.add_target_reference(*target.reference);
  const std::vector<size_t> refs =
      target.reference ? std::vector<size_t>{} : reference_frames(*target.track, options.reference_frames);
  VideoReader result(result_video);
  Frame f;
  cv::Mat image;
  if (result_to_target) {  // the target's frames in memory, each result frame at its mapped one
    if (!target.frames || target.frames->empty()) throw Error(target.video, "quality: a frame map needs the decoded frames");
    const std::vector<Frame>& tf = *target.frames;
    for (size_t t = 0, r = 0; t < tf.size(); ++t) {
      const bool ref = r < refs.size() && refs[r] == t;
      r += ref;
      meter.add_target_face(face_of(model, *target.track, face, t, tf[t].image), ref);
    }
    for (size_t k = 0; result.read(f); ++k) {
      if (k >= result_to_target->size()) throw Error(result_video, "has more frames than the frame map");
      const int t = (*result_to_target)[k];
      if (t < 0 || static_cast<size_t>(t) >= tf.size()) throw Error(result_video, "frame map points outside the target");
      check_size(result_video, f.image, tf[static_cast<size_t>(t)].image);
      const FaceFrame target_face = face_of(model, *target.track, face, static_cast<size_t>(t), tf[static_cast<size_t>(t)].image);
      meter.add_result(f.image, target_face);
      parse_result(k, static_cast<size_t>(t), f.image, target_face);
      progress(options, k, result_to_target->size());
    }
    return finish();
  }
  ClipFrames frames(target);
  size_t t = 0, r = 0;
  for (; result.read(f); ++t) {
    if (!frames.next(image)) throw Error(result_video, "has more frames than the target (" + std::to_string(t) + ")");
    check_size(result_video, f.image, image);
    const FaceFrame tf = face_of(model, *target.track, face, t, image);
    const bool ref = r < refs.size() && refs[r] == t;
    r += ref;
    meter.add_target_face(tf, ref);
    meter.add_result(f.image, tf);
    parse_result(t, t, f.image, tf);
    progress(options, t, target.track->frames.size());
  }
  // Target frames after the result's last still colour the target's reference.
  for (; frames.next(image); ++t) {
    const bool ref = r < refs.size() && refs[r] == t;
    r += ref;
    meter.add_target_face(face_of(model, *target.track, face, t, image), ref);
  }
  return finish();
}

}  // namespace facebooth
