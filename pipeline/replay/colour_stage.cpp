// Colour in time and the seam problem (stages.h): the occluder flags and the
// colour gains held in time over the whole clip, then the seam's inputs.
#include "pipeline/replay/stages.h"

namespace facebooth {

namespace {

// The occluder flags held in time (a majority over ±3 frames), so a vertex at
// the edge of the source's hair does not toggle the region frame by frame;
// an occluded vertex takes no part in the seam (it stays the target's).
void hold_occluders_in_time(std::vector<FrameSamples>& frames) {
  std::vector<std::vector<uint8_t>> occluded(frames.size());
  for (size_t k = 0; k < frames.size(); ++k) occluded[k] = std::move(frames[k].occluded);
  majority_in_time(occluded, kOccluderReach);
  for (size_t k = 0; k < frames.size(); ++k) {
    for (size_t v = 0; v < occluded[k].size(); ++v)
      if (occluded[k][v]) frames[k].active[v] = 0;
    frames[k].occluded = std::move(occluded[k]);
  }
}

void smooth_gains(std::vector<FrameSamples>& frames) {
  std::vector<GainField> gains(frames.size());
  for (size_t k = 0; k < frames.size(); ++k) gains[k] = std::move(frames[k].gain);
  smooth_gains_in_time(gains, ColourOptions{}.time_sigma);
  for (size_t k = 0; k < frames.size(); ++k) frames[k].gain = std::move(gains[k]);
}

}  // namespace

SeamProblem colour_in_time(VertexSamples& samples, const FaceRegion& region, const FaceModel& model,
                           ColourMode colour, bool temporal) {
  std::vector<FrameSamples>& frames = samples.frames;
  const size_t T = frames.size();
  hold_occluders_in_time(frames);
  if (colour == ColourMode::Auto) smooth_gains(frames);
  SeamProblem problem;
  problem.vertex_count = model.vertex_count();
  problem.edges = mesh_edges(model.topology());
  problem.target_hard = region.boundary;
  problem.temporal = temporal;
  problem.source.resize(T);
  problem.target.resize(T);
  problem.active.resize(T);
  problem.source_hard.resize(T);
  for (size_t k = 0; k < T; ++k) {
    problem.source[k] = apply_gain(frames[k].source, frames[k].gain);
    problem.target[k] = std::move(frames[k].target);
    problem.active[k] = std::move(frames[k].active);
    problem.source_hard[k] = std::move(frames[k].source_hard);
    frames[k].source = {};
  }
  return problem;
}

}  // namespace facebooth
