// The benchmarks' synthetic take and target (bench_daemon, bench_soak): the
// fixtures' pair of one face (the target retimed, a = 0.1 of the clip) at
// 30 fps, written as DIR/clips/source.mp4 and DIR/clips/target.mp4, and the
// target prepared into DIR/prepared with the default model (the clips in a
// folder of their own: the daemon refuses an output folder inside the active
// target's clip folder, config.h check_output_dir). Throws facebooth::Error.
#pragma once

#include <filesystem>

#include "fixtures/fixtures.h"
#include "pipeline/landmarks/landmarks.h"
#include "pipeline/media/media.h"
#include "pipeline/model/model.h"
#include "pipeline/replay/replay.h"

namespace facebooth::bench {

inline void write_fixture_clips(const std::filesystem::path& dir, int width, int height, int frames,
                                LandmarkDetector& detector) {
  fixtures::FixtureSpec spec;
  spec.width = width;
  spec.height = height;
  spec.frames = frames;
  spec.fps = 30;
  std::filesystem::create_directories(dir / "clips");
  const fixtures::Pair pair = fixtures::generate_pair(spec, 0.1 * (frames - 1) / spec.fps, detector);
  for (const auto* q : {&pair.source, &pair.target}) {
    VideoWriterOptions o;
    o.fps = spec.fps;
    VideoWriter w((dir / "clips" / (q == &pair.source ? "source.mp4" : "target.mp4")).string(), width, height, o);
    for (const auto& img : q->images) w.write(img);
    w.finish();
  }
  const FaceModel model = FaceModel::load(FaceModel::default_path());
  prepare_target((dir / "clips" / "target.mp4").string(), (dir / "prepared").string(), model, detector);
}

}  // namespace facebooth::bench
