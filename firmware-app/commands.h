// The facebooth CLI's subcommands. Each add_*_command registers one CLI11
// subcommand whose callback does the work through the pipeline libraries;
// errors are facebooth::Error, caught and printed once by main().
#pragma once

#include <CLI/CLI.hpp>

namespace facebooth::cli {

void add_probe_command(CLI::App& app);
void add_model_command(CLI::App& app);
void add_track_command(CLI::App& app);
void add_replay_commands(CLI::App& app);  // prepare, replay, align, eval

}  // namespace facebooth::cli
