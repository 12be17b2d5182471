// Retime stage (stages.h): the DTW of Eq. 6 on both tracks' inner-lip loops,
// as the output's frame pairs.
#include <algorithm>

#include "pipeline/replay/stages.h"

namespace facebooth {

std::vector<Eigen::Matrix3Xf> lip_sequence(const Track& track, const FaceModel& model) {
  std::vector<Eigen::Matrix3Xf> out(track.frames.size());
  Eigen::Matrix3Xf last = lip_loop(model.topology().inner_lip_loop, track.neutral_face(model));
  for (size_t t = 0; t < track.frames.size(); ++t) {
    if (track.frames[t].tracked) last = lip_loop(model.topology().inner_lip_loop, track.face(model, t));
    out[t] = last;
  }
  return out;
}

std::vector<float> lower_lip_signal(const std::vector<Eigen::Matrix3Xf>& lips, const Topology& topo) {
  const auto it = std::find(topo.inner_lip_loop.begin(), topo.inner_lip_loop.end(), topo.lower_lip_centre);
  const Eigen::Index k = it == topo.inner_lip_loop.end() ? 0 : it - topo.inner_lip_loop.begin();
  std::vector<float> y;
  for (const auto& l : lips) y.push_back(l(1, k));
  return y;
}

std::vector<std::pair<int, int>> RetimedPairs::frame_pairs() const {
  std::vector<std::pair<int, int>> out;
  out.reserve(pairs.size());
  for (const Pairing& p : pairs) out.emplace_back(p.source, p.target);
  return out;
}

bool both_tracked(const TrackedClip& source, const TrackedClip& target, const Pairing& p) {
  return source.track.frames[static_cast<size_t>(p.source)].tracked &&
         target.track.frames[static_cast<size_t>(p.target)].tracked;
}

RetimedPairs retime_clips(const TrackedClip& source, const TrackedClip& target, RetimeDirection direction,
                          const FaceModel& model) {
  RetimedPairs r;
  r.direction = direction;
  const std::vector<Eigen::Matrix3Xf> slips = lip_sequence(source.track, model), tlips = lip_sequence(target.track, model);
  // Time is each clip's own: its frames' presentation times (variable rates included).
  r.source_time = clip_timing(source);
  r.target_time = clip_timing(target);
  RetimeOptions ro;
  ro.direction = direction;
  ro.source_fps = r.source_time.fps;
  ro.target_fps = r.target_time.fps;
  ro.source_times_s = r.source_time.times_s;
  ro.target_times_s = r.target_time.times_s;
  r.retime = retime(slips, tlips, ro);
  const std::vector<int>& map = r.retime.map;
  r.pairs.reserve(map.size());
  for (size_t k = 0; k < map.size(); ++k)
    r.pairs.push_back(direction == RetimeDirection::TargetToSource ? Pairing{static_cast<int>(k), map[k]}
                                                                   : Pairing{map[k], static_cast<int>(k)});
  r.source_lip = lower_lip_signal(slips, model.topology());
  r.target_lip = lower_lip_signal(tlips, model.topology());
  return r;
}

}  // namespace facebooth
