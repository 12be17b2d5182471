// evaluate_result (quality.h): a result video against its tracked clips,
// streamed — the source once for its colours and reference descriptors, then
// the target and the result in lockstep.
#include <algorithm>
#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include <opencv2/imgcodecs.hpp>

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

// eval --debug: the worst frames drawn (QualityMeter::draw), a second pass over the result.
void write_debug(const QualityReport& q, const QualityMeter& meter, const std::string& result_video,
                 const QualityClip& target, const FaceModel& model, const std::vector<uint8_t>& face,
                 const std::vector<int>* result_to_target) {
  const std::string& dir = meter.options().debug_dir;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw Error(dir, "cannot create the debug folder (" + ec.message() + ")");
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
    std::vector<uchar> png;
    cv::imencode(".png", drawn, png);
    for (const std::string& kind : it->second)
      write_file_atomically((fs::path(dir) / (kind + "_" + std::to_string(k) + ".png")).string(),
                            std::string(png.begin(), png.end()));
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
  if (source) {
    ClipFrames frames(*source);
    if (source->reference) meter.add_source_reference(*source->reference);
    const std::vector<size_t> refs =
        source->reference ? std::vector<size_t>{} : reference_frames(*source->track, options.reference_frames);
    cv::Mat image;
    for (size_t t = 0, r = 0; frames.next(image); ++t) {
      const bool ref = r < refs.size() && refs[r] == t;
      r += ref;
      meter.add_source_face(face_of(model, *source->track, face, t, image), ref);
    }
  }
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
      meter.add_result(f.image, face_of(model, *target.track, face, static_cast<size_t>(t), tf[static_cast<size_t>(t)].image));
      progress(options, k, result_to_target->size());
    }
    const QualityReport q = meter.finish();
    if (!options.debug_dir.empty()) write_debug(q, meter, result_video, target, model, face, result_to_target);
    return q;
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
    progress(options, t, target.track->frames.size());
  }
  // Target frames after the result's last still colour the target's reference.
  for (; frames.next(image); ++t) {
    const bool ref = r < refs.size() && refs[r] == t;
    r += ref;
    meter.add_target_face(face_of(model, *target.track, face, t, image), ref);
  }
  const QualityReport q = meter.finish();
  if (!options.debug_dir.empty()) write_debug(q, meter, result_video, target, model, face, nullptr);
  return q;
}

}  // namespace facebooth
