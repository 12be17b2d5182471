// faceboothd with a real face video (../shared/media) as the camera.
#include <catch2/catch.hpp>

#include <filesystem>

#include "firmware-app/daemon/job.h"
#include "pipeline/media/media.h"
#include "tests/daemon/booth.h"
#include "tests/daemon/daemon_test_util.h"

using namespace facebooth;
using namespace facebooth::test;
using nlohmann::json;

TEST_CASE("faceboothd: a real talking-face clip as the camera, 3 s take into a prepared target", "[daemon][run][shared]") {
  const FixtureClips& clips = fixture_clips(320, 320, 90);
  const std::string clip = std::string(FACEBOOTH_SHARED_DIR) + "/media/clip_grid_swiz3n_man_bluebg_talking_lowres.mpg";
  const Booth b = write_booth("shared", "file:" + clip + "?pace=real", clips.prepared, "0.2 press\n",
                              "[take]\nlength_s = 3\n[replay]\naudio = \"none\"\n"
                              "[privacy]\nkeep_takes_h = 24\n");  // the take is probed below
  DaemonProcess d(b.config, b.log);
  const json s = wait_first_take(b.state, 240, &d);
  INFO(read_text(b.log));
  REQUIRE(s["takes_done"] == 1);
  const VideoInfo v = probe(s["last_result"]);
  CHECK(v.frame_count == clips.frames);
  CHECK(v.width == 320);
  const auto jobs = daemon::load_jobs(b.state);
  REQUIRE(jobs.size() == 1);
  const VideoInfo take = probe(jobs[0].take);
  CHECK(take.frame_count == jobs[0].frames);
  CHECK(static_cast<double>(take.frame_count) == Approx(3 * take.fps).margin(1));
  CHECK(d.terminate() == 0);
}
