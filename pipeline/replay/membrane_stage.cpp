// Membrane stage (stages.h): the mean-value-coordinate membrane at the
// vertices of every frame (§6), then smoothed in time on the mesh.
#include "pipeline/replay/stages.h"
#include "pipeline/replay/two_threads.h"

namespace facebooth {

BlendOptions membrane_options(MembraneKind kind, ColourMode colour) {
  BlendOptions bo;
  bo.membrane = kind;
  bo.seam_chroma_reach = colour == ColourMode::Auto ? kSeamChromaReach : 0.0;
  return bo;
}

VertexMembrane frame_membrane(const SeamProblem& problem, const std::vector<uint8_t>& labels,
                              const FrameSamples& samples, const Topology& topology, size_t k,
                              const BlendOptions& options) {
  BlendInput in;
  in.topology = &topology;
  in.xy = samples.xy;
  in.visible = samples.visible;
  in.source_label = labels;
  in.seam_difference = seam_differences(problem.target[k], problem.source[k], options.membrane);
  in.seam_trusted = samples.trusted;
  return vertex_membrane(in, options);
}

Membranes membranes(const SeamProblem& problem, const SeamLabels& labels, const VertexSamples& samples,
                    const Topology& topology, const std::vector<uint8_t>& tracked, const BlendOptions& options) {
  const size_t T = problem.source.size();
  Membranes m;
  m.frames.resize(T);
  // One frame's membrane from its seam's robust differences; frames are independent.
  auto membrane_of = [&](size_t k) {
    if (tracked[k]) m.frames[k] = frame_membrane(problem, labels.source[k], samples.frames[k], topology, k, options);
  };
  // This thread takes the even frames, a helper the odd.
  on_two_threads([&] { for (size_t k = 1; k < T; k += 2) membrane_of(k); },
                 [&] { for (size_t k = 0; k < T; k += 2) membrane_of(k); }, [] {});
  smooth_membrane_in_time(m.frames, kMembraneSigma);
  return m;
}

}  // namespace facebooth
