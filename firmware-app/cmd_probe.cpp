// `facebooth probe FILE [--json]`: what media::probe() says about a file, for
// people (aligned lines) or for scripts (one JSON object on one line).
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "firmware-app/commands.h"
#include "pipeline/media/media.h"

namespace facebooth::cli {

namespace {

struct ProbeArgs {
  std::string file;
  bool json = false;
};

nlohmann::json to_json(const VideoInfo& v) {
  nlohmann::json j = {
      {"path", v.path},           {"container", v.container},     {"codec", v.codec},
      {"width", v.width},         {"height", v.height},           {"fps", v.fps},
      {"frame_count", v.frame_count}, {"duration_s", v.duration_s}, {"audio", nullptr},
      {"variable_frame_rate", v.variable_frame_rate}, {"start_s", v.start_s},
  };
  if (v.audio)
    j["audio"] = {{"codec", v.audio->codec},
                  {"sample_rate", v.audio->sample_rate},
                  {"channels", v.audio->channels},
                  {"duration_s", v.audio->duration_s}};
  return j;
}

void print_human(const VideoInfo& v) {
  std::printf("file:      %s\n", v.path.c_str());
  std::printf("container: %s\n", v.container.c_str());
  std::printf("video:     %s, %dx%d, %.3f fps%s\n", v.codec.c_str(), v.width, v.height, v.fps,
              v.variable_frame_rate ? " (variable, average)" : "");
  std::printf("frames:    %lld\n", static_cast<long long>(v.frame_count));
  std::printf("duration:  %.3f s\n", v.duration_s);
  if (v.start_s > 0) std::printf("starts:    %.3f s into its sound's clock\n", v.start_s);
  if (v.audio)
    std::printf("audio:     %s, %d Hz, %d channel%s, %.3f s\n", v.audio->codec.c_str(), v.audio->sample_rate,
                v.audio->channels, v.audio->channels == 1 ? "" : "s", v.audio->duration_s);
  else
    std::printf("audio:     none\n");
}

}  // namespace

void add_probe_command(CLI::App& app) {
  // Shared with the callback, which CLI11 keeps for the app's lifetime.
  auto args = std::make_shared<ProbeArgs>();
  CLI::App* cmd = app.add_subcommand("probe", "Describe a video file: codec, size, fps, frames, duration, audio");
  cmd->add_option("FILE", args->file, "video file (MP4, MPG, AVI, ...)")->required();
  cmd->add_flag("--json", args->json, "print one JSON object instead of lines");
  cmd->callback([args] {
    const VideoInfo v = probe(args->file);
    if (args->json)
      std::printf("%s\n", to_json(v).dump().c_str());
    else
      print_human(v);
  });
}

}  // namespace facebooth::cli
