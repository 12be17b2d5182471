// facebooth: the command-line front end. Thin: parse, call the pipeline, report.
#include <cstdio>
#include <exception>

#include "firmware-app/commands.h"
#include "pipeline/common/error.h"
#include "pipeline/common/malloc_arenas.h"

int main(int argc, char** argv) {
  facebooth::limit_malloc_arenas();  // before any thread: a replay's RSS (malloc_arenas.h)
  CLI::App app{"facebooth: video face replacement (Dale et al. 2011)"};
  app.require_subcommand(1);
  facebooth::cli::add_probe_command(app);
  facebooth::cli::add_model_command(app);
  facebooth::cli::add_track_command(app);
  facebooth::cli::add_replay_commands(app);
  facebooth::cli::add_batch_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const facebooth::Error& e) {
    std::fprintf(stderr, "facebooth: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "facebooth: internal error: %s\n", e.what());
    return 2;
  }
  return 0;
}

#if defined(__SANITIZE_ADDRESS__)
// ASan build only: GLib's one-time GStreamer allocation is not a leak of ours.
extern "C" const char* __lsan_default_suppressions() { return "leak:libglib-2.0.so\n"; }
#endif
