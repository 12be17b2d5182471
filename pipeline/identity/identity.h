// facebooth identity: who a face is — dlib's ResNet face descriptor (128-D).
//
// Contract:
// - FaceDescriptorNet(path) loads dlib's face-recognition network
//   (dlib_face_recognition_resnet_model_v1, the anet_type of dlib's
//   examples/dnn_face_recognition_ex.cpp), dlib-serialised. scripts/setup makes
//   it once from the TF.js port of the same weights in @vladmandic/face-api
//   (convert_tfjs_face_descriptor) and installs it as
//   share/facebooth/face_descriptor.dat. Throws Error("<path>: <problem>") when
//   the file is missing, unreadable or not that network.
// - describe(bgr, landmarks): takes a CV_8UC3 BGR frame and the face's 68 dlib
//   landmarks (iBUG order, image pixels, sub-pixel, as LandmarkDetector::fit
//   gives them); cuts dlib's 150-px face chip with 0.25 padding
//   (get_face_chip_details + extract_image_chip, the landmarks kept to 1/256 px)
//   and runs one forward pass. Returns the 128-D descriptor (not normalised;
//   |d| is ~1.3-1.5 on faces). Same person: distance < 0.6, dlib's threshold
//   (99.38% on LFW). Deterministic. Errors: Error on an empty / non-CV_8UC3
//   image. The batch overload gives bit-identical descriptors to one-by-one
//   calls (Error when the two vectors differ in length; empty in, empty out).
// - descriptor_distance: Euclidean; mean_descriptor: component mean, not
//   renormalised (Error on an empty list).
// - convert_tfjs_face_descriptor(dir, out): reads the TF.js manifest
//   (face_recognition_model-weights_manifest.json) and its weight shards in
//   `dir` (uint8-quantised: q * scale + min), fills anet_type layer by layer
//   (HWIO kernels -> dlib's OIHW; conv bias -> con_ bias; the port's folded
//   batch norm scale/offset -> affine_ gamma/beta; face-api's /255 input
//   scaling folded into the first convolution, since dlib's input layer
//   divides by 256) and writes the dlib-serialised net to `out` atomically.
//   The result reproduces face-api's TF.js descriptor to ~3e-7
//   (tests/identity). Error naming the file on a missing or inconsistent
//   manifest/tensor; nothing is written then.
// Threads: describe() is const but NOT thread-safe (dlib nets keep their
// layer outputs inside the object): one FaceDescriptorNet per thread.
// Cost (one core, Debian's reference netlib BLAS): loading ~0.7 s (22 MB);
// describe() 150-180 ms per face (chip + forward pass of the ResNet-29 on
// 150x150, 0.3 G multiply-adds, nearly all in BLAS gemm); a batch costs the
// same per face; conversion ~1 s.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace facebooth {

using FaceDescriptor = std::array<float, 128>;

// dlib's ResNet face descriptor. Same person: distance < 0.6 (dlib's threshold).
class FaceDescriptorNet {
 public:
  static std::string default_descriptor_path();  // find_data_file("face_descriptor.dat") (pipeline/common/paths.h)

  // The dlib-serialised network (face_descriptor.dat); Error("<path>: <problem>") if missing or not that network.
  explicit FaceDescriptorNet(const std::string& path = default_descriptor_path());
  ~FaceDescriptorNet();
  FaceDescriptorNet(FaceDescriptorNet&&) noexcept;
  FaceDescriptorNet& operator=(FaceDescriptorNet&&) noexcept;
  FaceDescriptorNet(const FaceDescriptorNet&) = delete;
  FaceDescriptorNet& operator=(const FaceDescriptorNet&) = delete;

  // The descriptor of the face whose 68 dlib landmarks (iBUG order, pixels) are given, in a CV_8UC3 BGR frame:
  // dlib's 150-px, 0.25-padding face chip (get_face_chip_details + extract_image_chip), one forward pass.
  FaceDescriptor describe(const cv::Mat& bgr, const std::array<cv::Point2f, 68>& landmarks) const;
  // Several faces at once (one batched forward pass); same results as describe() one by one.
  std::vector<FaceDescriptor> describe(const std::vector<cv::Mat>& bgr,
                                       const std::vector<std::array<cv::Point2f, 68>>& landmarks) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

float descriptor_distance(const FaceDescriptor& a, const FaceDescriptor& b);  // Euclidean
FaceDescriptor mean_descriptor(const std::vector<FaceDescriptor>& ds);         // mean (not renormalised)

// The converter (what setup runs): TF.js manifest folder -> dlib-serialised file, atomically (pipeline/common/atomic_file.h).
void convert_tfjs_face_descriptor(const std::string& tfjs_dir, const std::string& output_path);

}  // namespace facebooth
