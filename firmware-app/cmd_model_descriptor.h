// facebooth model descriptor: face-api's TF.js port of dlib's ResNet face
// descriptor -> dlib's face_descriptor.dat (what scripts/setup runs once).
// A header so that `model` registers it with one line (cmd_model.cpp).
#pragma once

#include <cstdio>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "pipeline/common/paths.h"
#include "pipeline/identity/identity.h"

namespace facebooth::cli {

inline void add_model_descriptor_command(CLI::App* model) {
  struct Args {
    std::string tfjs, output;
  };
  auto a = std::make_shared<Args>();
  CLI::App* d = model->add_subcommand(
      "descriptor", "convert @vladmandic/face-api's TF.js face_recognition_model to dlib's face_descriptor.dat");
  d->add_option("--tfjs", a->tfjs, "folder with face_recognition_model-weights_manifest.json and its .bin "
                                   "(default: the set-up's cache, <cache>/face-api)");
  d->add_option("-o,--output", a->output, "dlib file to write (face_descriptor.dat)")->required();
  d->callback([a] {
    const std::string dir = a->tfjs.empty() ? cache_dir() + "/face-api" : a->tfjs;
    convert_tfjs_face_descriptor(dir, a->output);  // an error is one line on stderr, nothing before it
    FaceDescriptorNet check(a->output);  // it loads as dlib's network
    std::printf("%s: dlib ResNet face descriptor (dlib_face_recognition_resnet_model_v1), from face-api's TF.js net in %s\n",
                a->output.c_str(), dir.c_str());
  });
}

}  // namespace facebooth::cli
