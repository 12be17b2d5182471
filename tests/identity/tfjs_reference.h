// The slow, obvious twin of the converted network: face-api's
// FaceRecognitionNet.forwardInput() (@vladmandic/face-api 1.7.15,
// src/faceRecognitionNet/*.ts) written out in plain loops, in double, over the
// TF.js tensors as tfjs-core's io.decodeWeights dequantises them. It shares no
// code with pipeline/identity (own manifest reader, own layer order): what it
// agrees with, it agrees with independently.
// Cost: ~2 s per 150x150 input (0.3 G multiply-adds in naive loops).
#pragma once

#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace fbtest {

struct RefTensor {
  std::vector<int> shape;
  std::vector<double> v;
};

// name -> dequantised tensor, from <dir>/face_recognition_model-weights_manifest.json.
std::map<std::string, RefTensor> load_tfjs_reference(const std::string& dir);

// The 128-D TF.js descriptor of an RGB image (CV_8UC3 or CV_32FC3 with values
// 0..255, R,G,B channel order), any size: toBatchTensor(150, true) (centred
// zero padding to a square, tf.image.resizeBilinear without align-corners when
// it is not 150x150), (x - mean) / 255, then the ResNet. `divisor` replaces the
// 255 (256 is dlib's input_rgb_image convention), to measure what that choice costs.
std::vector<double> tfjs_reference_descriptor(const std::map<std::string, RefTensor>& w, const cv::Mat& rgb,
                                              double divisor = 255.0);

}  // namespace fbtest
