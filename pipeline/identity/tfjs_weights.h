// facebooth identity, internal: the tensors of a TF.js "weights manifest" model.
//
// Contract: read_tfjs_weights(dir, manifest) parses <dir>/<manifest> (TF.js
// layers/graph weights manifest: groups of {paths, weights[{name, shape,
// dtype, quantization?}]}), concatenates each group's shard files in order and
// decodes every tensor to float32 the way tfjs-core's io.decodeWeights does:
// float32 as stored; uint8/uint16 quantisation as q * scale + min (computed in
// double, stored as float, like JavaScript); float16 quantisation as IEEE half.
// Tensors keep TF.js's row-major layout (conv kernels HWIO). Errors:
// Error("<file>: <problem>") on a missing file, bad JSON, an unsupported dtype
// or shards shorter/longer than the manifest says. No dlib here.
// Cost: one read of the shards (6.4 MB for face-api's recognition net), ~20 ms.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace facebooth::identity_internal {

struct TfjsTensor {
  std::string name;
  std::vector<int> shape;
  std::vector<float> values;  // row-major over shape
  size_t size() const { return values.size(); }
};

std::vector<TfjsTensor> read_tfjs_weights(const std::string& dir, const std::string& manifest_name);

}  // namespace facebooth::identity_internal
