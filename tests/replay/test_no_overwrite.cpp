// No input is ever lost: a prepared target keeps its own
// copy of the clip, and no command writes over an input — same path, another
// path to it, a hard link, a symlink, or the clip a prepared folder points at.
#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "firmware-app/daemon/job.h"
#include "pipeline/common/error.h"
#include "pipeline/common/same_file.h"
#include "pipeline/media/media.h"
#include "pipeline/replay/replay.h"
#include "tests/fixtures/fixture_test_util.h"

using namespace facebooth;
namespace fs = std::filesystem;

namespace {

const FaceModel& model() {
  static const FaceModel m = FaceModel::load(FaceModel::default_path());
  return m;
}

fs::path tmpdir() {
  const fs::path d = fs::temp_directory_path() / ("facebooth-test-no-overwrite-" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

std::string bytes(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// A short clip with a face (prepare tracks it).
std::string face_clip(const std::string& name) {
  const std::string made = (tmpdir() / "face_master.mp4").string();  // gone with the folder at a test's end
  const std::string p = (tmpdir() / name).string();
  if (!fs::exists(made)) {
    facebooth::fixtures::FixtureSpec s;
    s.photo = fbtest::require_photo("astronaut.png");
    s.frames = 8;
    s.seed = 31;
    const auto q = facebooth::fixtures::generate(s, fbtest::detector());
    VideoWriterOptions o;
    o.fps = s.fps;
    VideoWriter w(made, s.width, s.height, o);
    for (const cv::Mat& im : q.images) w.write(im);
    w.finish();
  }
  fs::copy_file(made, p, fs::copy_options::overwrite_existing);
  return p;
}

struct Run {
  int status = -1;
  std::string out;
};
Run run(const std::string& cmd) {
  Run r;
  FILE* f = ::popen((cmd + " 2>&1").c_str(), "r");
  REQUIRE(f);
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0) r.out.append(buf.data(), n);
  const int st = ::pclose(f);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}
std::string q(const std::string& s) { return "'" + s + "'"; }

}  // namespace

TEST_CASE("a prepared target keeps working when its clip is moved, and knows its files") {
  const fs::path d = tmpdir();
  const std::string clip = face_clip("target.mp4");
  const std::string dir = (d / "prepared").string();
  fs::remove_all(dir);
  prepare_target(clip, dir, model(), fbtest::detector());
  const std::string copy = prepared_clip_path(dir, clip);
  CHECK(copy == (fs::path(dir) / "clip.mp4").string());
  REQUIRE(fs::exists(copy));
  CHECK(same_file(copy, clip));  // a hard link: same file system here
  CHECK(fs::hard_link_count(clip) == 2);

  const std::vector<std::string> files = target_inputs(dir);
  CHECK(std::find(files.begin(), files.end(), copy) != files.end());
  CHECK(std::find(files.begin(), files.end(), (fs::path(dir) / "target.json").string()) != files.end());
  CHECK(std::find(files.begin(), files.end(), fs::absolute(clip).lexically_normal().string()) != files.end());
  CHECK_THROWS_WITH(refuse_overwrite(clip, files), Catch::Contains("is the same file as the input"));
  CHECK_THROWS_WITH(refuse_overwrite(copy, files), Catch::Contains(copy));
  CHECK_NOTHROW(refuse_overwrite((d / "result.mp4").string(), files));

  // The original moves away: the folder's copy carries on, frame for frame.
  const std::string moved = (d / "moved.mp4").string();
  fs::rename(clip, moved);
  TrackedClip t = load_target(dir, model(), fbtest::detector(), true);
  CHECK(t.video == copy);
  t.load_frames();
  CHECK(t.frames.size() == 8);
  // Prepared again from its own copy: nothing to link, the clip untouched.
  const std::string before = bytes(copy);
  prepare_target(copy, dir, model(), fbtest::detector());
  CHECK(bytes(copy) == before);
  // The daemon's jobs: a record whose output or take is one of the target's files is refused.
  {
    daemon::Job j;
    j.target = dir;
    j.take = (d / "take.mp4").string();
    j.track = (d / "take.track.json").string();
    j.output = (d / "out.mp4").string();
    CHECK_NOTHROW(daemon::check_job_paths(j));
    for (const std::string& bad : {copy, (fs::path(dir) / "target.json").string(), j.take}) {
      daemon::Job k = j;
      k.output = bad;
      CHECK_THROWS_WITH(daemon::check_job_paths(k), Catch::Contains("is the same file as the input"));
    }
    daemon::Job k = j;
    k.take = copy;
    CHECK_THROWS_WITH(daemon::check_job_paths(k), Catch::Contains(copy));
  }
  // Both gone: one line naming the folder's copy and the original.
  fs::remove(copy);
  fs::remove(moved);
  const std::string json = (fs::path(dir) / "target.json").string();
  CHECK_THROWS_WITH(load_target(dir, model(), fbtest::detector(), true),
                    Catch::Contains(json) && Catch::Contains(copy) && Catch::Contains("missing"));
  // prepare refuses a folder that is the clip itself, before any tracking.
  const std::string clip2 = face_clip("target2.mp4");
  CHECK_THROWS_WITH(prepare_target(clip2, clip2, model(), fbtest::detector()),
                    Catch::Contains("is the same file as the input " + clip2));
  fs::remove_all(d);
}

TEST_CASE("facebooth replay/prepare/track/align refuse an output that is an input, before any work") {
  const std::string bin = std::string(FACEBOOTH_BIN_DIR) + "/facebooth";
  REQUIRE(fs::exists(bin));  // built with the tests (ctest runs after the whole build)
  const fs::path d = tmpdir();
  const std::string target = face_clip("t.mp4"), source = face_clip("s.mp4");
  fs::create_hard_link(target, d / "hard.mp4");
  fs::create_symlink(target, d / "sym.mp4");
  const std::string dir = (d / "prep").string();
  fs::remove_all(dir);
  prepare_target(target, dir, model(), fbtest::detector());
  const std::string original = bytes(target), track = (d / "s.track.json").string();
  const std::string cd = "cd " + q(d.string()) + " && ";
  struct Case {
    std::string cmd, output, input;
  };
  const std::vector<Case> cases = {
      {"replay --source s.mp4 --target t.mp4 -o t.mp4", "t.mp4", "t.mp4"},
      {"replay --source s.mp4 --target t.mp4 -o ./t.mp4", "./t.mp4", "t.mp4"},
      {"replay --source s.mp4 --target t.mp4 -o hard.mp4", "hard.mp4", "t.mp4"},
      {"replay --source s.mp4 --target t.mp4 -o sym.mp4", "sym.mp4", "t.mp4"},
      {"replay --source s.mp4 --target t.mp4 -o s.mp4", "s.mp4", "s.mp4"},
      {"replay --source s.mp4 --target prep -o t.mp4", "t.mp4", "prep/clip.mp4"},
      {"replay --source s.mp4 --target prep -o prep/clip.mp4", "prep/clip.mp4", "prep/clip.mp4"},
      {"replay --source s.mp4 --target prep -o prep/target.json", "prep/target.json", "prep/target.json"},
      {"prepare t.mp4 -o t.mp4", "t.mp4", "t.mp4"},
      {"track t.mp4 -o hard.mp4", "hard.mp4", "t.mp4"},
      {"track t.mp4 -o s.track.json --overlay sym.mp4", "sym.mp4", "t.mp4"},
      {"align --source s.mp4 --target prep --preview hard.mp4", "hard.mp4", "prep/clip.mp4"},
      {"align --source s.mp4 --target t.mp4 --retime-plot s.mp4", "s.mp4", "s.mp4"},
  };
  for (const Case& c : cases) {
    INFO(c.cmd);
    // Refused before the model, the predictor or a frame is loaded: with both
    // pointing at files that do not exist, the refusal is still the one line
    // (a load first would fail on them instead). No clock: a sanitizer build
    // on a loaded machine takes seconds only to start.
    const Run r = run(cd + q(bin) + " " + c.cmd + " -q --model no-such-model.fbm --landmarks no-such-predictor.dat");
    CHECK(r.status == 1);
    CHECK(r.out == "facebooth: " + c.output + ": is the same file as the input " + c.input +
                       "; refusing to overwrite it (choose another output)\n");
  }
  CHECK(bytes(target) == original);
  CHECK(bytes((d / "hard.mp4").string()) == original);
  CHECK(bytes(prepared_clip_path(dir, target)) == original);
  CHECK_FALSE(fs::exists(track));
  fs::remove_all(d);
}
