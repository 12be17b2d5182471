// faceboothd with a real face video (../shared/media) as the camera.
#include <catch2/catch.hpp>

#include <filesystem>

#include "firmware-app/daemon/job.h"
#include "pipeline/media/media.h"
#include "tests/daemon/daemon_test_util.h"

using namespace facebooth;
using namespace facebooth::test;
using nlohmann::json;

TEST_CASE("faceboothd: a real talking-face clip as the camera, 3 s take into a prepared target", "[daemon][run][shared]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const std::string clip = std::string(FACEBOOTH_SHARED_DIR) + "/media/clip_grid_swiz3n_man_bluebg_talking_lowres.mpg";
  const std::string dir = fresh_dir("shared");
  const std::string state = dir + "/state", script = dir + "/presses.txt", config = dir + "/faceboothd.toml";
  write_text(script, "0.2 press\n");
  write_text(config, "[camera]\nspec = \"file:" + clip + "?pace=real\"\n[trigger]\nspec = \"script:" + script +
                         "\"\n[targets]\nfolders = [\"" + clips.prepared + "\"]\n[take]\nlength_s = 3\n[paths]\noutput = \"" +
                         dir + "/output\"\nstate = \"" + state + "\"\n[replay]\naudio = \"none\"\n");
  DaemonProcess d(config, dir + "/faceboothd.log");
  const json s = wait_status(state, [](const json& j) { return (j["takes_done"] == 1 || j["takes_failed"] == 1) && j["state"] == "idle"; }, 240, &d);
  INFO(read_text(dir + "/faceboothd.log"));
  REQUIRE(s["takes_done"] == 1);
  const VideoInfo v = probe(s["last_result"]);
  CHECK(v.frame_count == clips.frames);
  CHECK(v.width == 320);
  const auto jobs = daemon::load_jobs(state);
  REQUIRE(jobs.size() == 1);
  const VideoInfo take = probe(jobs[0].take);
  CHECK(take.frame_count == jobs[0].frames);
  CHECK(static_cast<double>(take.frame_count) == Approx(3 * take.fps).margin(1));
  CHECK(d.terminate() == 0);
}
