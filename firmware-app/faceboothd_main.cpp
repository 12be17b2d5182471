// faceboothd: the appliance daemon (button -> record take -> composite).
//
// Not built yet: the state machine, GPIO trigger, V4L2/libcamera capture and
// systemd integration are issue 7. Until then the daemon refuses to start with
// a clear message instead of pretending to run.
#include <cstdio>

#include <CLI/CLI.hpp>

int main(int argc, char** argv) {
  CLI::App app{"faceboothd: the facebooth appliance daemon"};
  std::string config = "/etc/facebooth/faceboothd.toml";
  app.add_option("-c,--config", config, "configuration file (TOML)");
  CLI11_PARSE(app, argc, argv);
  std::fprintf(stderr,
               "faceboothd: the daemon is not implemented yet (capture, trigger and the "
               "record/composite state machine are still to come); use 'facebooth' for offline work\n");
  return 3;
}
