#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/common/progress.h"

namespace fs = std::filesystem;
using namespace facebooth;

TEST_CASE("Error is one line in the subject: problem format") {
  Error e("clip.mp4", "not a video\nfile");
  CHECK(std::string(e.what()) == "clip.mp4: not a video file");
}

TEST_CASE("AtomicFile leaves nothing under the final name unless committed") {
  const fs::path dir = fs::temp_directory_path() / ("fb_atomic_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string final_path = (dir / "out.bin").string();
  {
    AtomicFile f(final_path);
    std::ofstream(f.temp_path()) << "half";
    CHECK(fs::exists(f.temp_path()));
    CHECK(fs::path(f.temp_path()).extension() == ".bin");
  }  // no commit: as if the job failed
  CHECK_FALSE(fs::exists(final_path));
  CHECK(fs::is_empty(dir));

  write_file_atomically(final_path, "good");
  std::ifstream in(final_path);
  std::string s;
  in >> s;
  CHECK(s == "good");
  CHECK(std::distance(fs::directory_iterator(dir), fs::directory_iterator()) == 1);
  fs::remove_all(dir);
}

TEST_CASE("AtomicFile names a missing output folder") {
  CHECK_THROWS_WITH(AtomicFile("/nonexistent-dir/x.mp4"), Catch::Contains("/nonexistent-dir/x.mp4") &&
                                                              Catch::Contains("does not exist"));
}

TEST_CASE("Progress reports fractions to its callback and ends at 1") {
  double last = -1;
  int calls = 0;
  {
    Progress p("test", 10, /*quiet=*/true, [&](const std::string&, double f) {
      last = f;
      ++calls;
    });
    p.advance(5);
    CHECK(p.fraction() == Approx(0.5));
  }
  CHECK(last == Approx(1.0));
  CHECK(calls >= 1);
}
