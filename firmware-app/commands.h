// The facebooth CLI's subcommands. Each add_*_command registers one CLI11
// subcommand whose callback does the work through the pipeline libraries;
// errors are facebooth::Error, caught and printed once by main().
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "pipeline/landmarks/landmarks.h"
#include "pipeline/model/model.h"

namespace facebooth::cli {

void add_probe_command(CLI::App& app);
void add_model_command(CLI::App& app);
void add_track_command(CLI::App& app);
void add_replay_commands(CLI::App& app);  // prepare, replay, align, eval
void add_batch_command(CLI::App& app);    // many shots from a manifest (firmware-app/batch)

// Options every pipeline command takes: --model, --landmarks, -q.
struct CommonArgs {
  std::string model, predictor = LandmarkDetector::kDefaultPredictor;
  bool quiet = false;
  FaceModel load_model() const { return FaceModel::load(model.empty() ? FaceModel::default_path() : model); }
};
inline void add_common(CLI::App* cmd, CommonArgs& c) {
  cmd->add_option("--model", c.model, "face model file (default: the installed default.fbm)");
  cmd->add_option("--landmarks", c.predictor, "dlib 68-point shape predictor");
  cmd->add_flag("-q,--quiet", c.quiet, "no progress output");
}

}  // namespace facebooth::cli
