// Descriptor arithmetic: no dlib, no network.
#include <cmath>

#include "pipeline/common/error.h"
#include "pipeline/identity/identity.h"

namespace facebooth {

float descriptor_distance(const FaceDescriptor& a, const FaceDescriptor& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
  return static_cast<float>(std::sqrt(s));
}

FaceDescriptor mean_descriptor(const std::vector<FaceDescriptor>& ds) {
  if (ds.empty()) throw Error("mean_descriptor", "no descriptors");
  std::array<double, 128> sum{};
  for (const auto& d : ds)
    for (size_t i = 0; i < d.size(); ++i) sum[i] += d[i];
  FaceDescriptor m{};
  for (size_t i = 0; i < m.size(); ++i) m[i] = static_cast<float>(sum[i] / static_cast<double>(ds.size()));
  return m;
}

}  // namespace facebooth
