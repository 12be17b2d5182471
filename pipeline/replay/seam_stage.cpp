// Seam stage (stages.h): the labels of every vertex in every frame (§6, Eq. 7–8).
#include "pipeline/replay/stages.h"

namespace facebooth {

SeamLabels cut_seam(const SeamProblem& problem, BlendMethod method) {
  switch (method) {
    case BlendMethod::MaskSeam: return mask_seam(problem);
    case BlendMethod::Classic: {  // no seam: the classic swap composites its own hull
      SeamLabels labels;
      labels.source.assign(problem.source.size(), std::vector<uint8_t>(static_cast<size_t>(problem.vertex_count), 0));
      return labels;
    }
    case BlendMethod::Seam:
    case BlendMethod::FrameSeam: break;  // the problem's `temporal` tells the two apart
  }
  return solve_seam(problem);
}

}  // namespace facebooth
