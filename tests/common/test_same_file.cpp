// same_file() / refuse_overwrite(): every way two paths can name one file.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "pipeline/common/error.h"
#include "pipeline/common/same_file.h"

namespace fs = std::filesystem;
using namespace facebooth;

namespace {

struct Dir {
  fs::path path = fs::temp_directory_path() / ("fb_same_file_" + std::to_string(::getpid()));
  Dir() {
    fs::remove_all(path);
    fs::create_directories(path / "sub");
    std::ofstream(path / "clip.mp4") << "the user's clip";
    std::ofstream(path / "other.mp4") << "another clip";
  }
  ~Dir() { fs::remove_all(path); }
  std::string operator/(const std::string& name) const { return (path / name).string(); }
};

std::string contents(const std::string& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

TEST_CASE("same_file: same path, spelled otherwise, hard link, symlink") {
  Dir d;
  const std::string clip = d / "clip.mp4";
  CHECK(same_file(clip, clip));
  CHECK(same_file(clip, d / "sub/../clip.mp4"));
  CHECK(same_file(clip, (d.path / "." / "clip.mp4").string()));
  fs::create_hard_link(clip, d / "linked.mp4");
  CHECK(same_file(clip, d / "linked.mp4"));
  fs::create_symlink(clip, d / "sym.mp4");
  CHECK(same_file(d / "sym.mp4", clip));
  fs::create_directory_symlink(d.path, d / "sub/up");
  CHECK(same_file(d / "sub/up/clip.mp4", clip));
  // Relative to the working folder: "clip.mp4" and "./clip.mp4" from inside it.
  const fs::path cwd = fs::current_path();
  fs::current_path(d.path);
  CHECK(same_file("clip.mp4", "./clip.mp4"));
  CHECK(same_file("clip.mp4", clip));
  CHECK(same_file("sub/../linked.mp4", clip));
  fs::current_path(cwd);

  CHECK_FALSE(same_file(clip, d / "other.mp4"));
  CHECK_FALSE(same_file(clip, d / "new.mp4"));       // nonexistent: not the same as an existing file
  CHECK_FALSE(same_file(d / "a.mp4", d / "b.mp4"));  // two new names
  CHECK(same_file(d / "new.mp4", d / "sub/../new.mp4"));
  CHECK_FALSE(same_file("", clip));
  CHECK_FALSE(same_file(clip, ""));
}

TEST_CASE("refuse_overwrite names both paths and leaves the input as it was") {
  Dir d;
  const std::string clip = d / "clip.mp4";
  fs::create_hard_link(clip, d / "linked.mp4");
  fs::create_symlink(clip, d / "sym.mp4");
  for (const std::string& out : {clip, d / "linked.mp4", d / "sym.mp4", d / "sub/../clip.mp4"}) {
    CHECK_THROWS_MATCHES(refuse_overwrite(out, {d / "other.mp4", clip}), Error,
                         Catch::Matchers::Message(out + ": is the same file as the input " + clip +
                                                  "; refusing to overwrite it (choose another output)"));
  }
  CHECK(contents(clip) == "the user's clip");
  CHECK_NOTHROW(refuse_overwrite(d / "result.mp4", {clip, d / "other.mp4", ""}));  // a new name is fine
  CHECK_NOTHROW(refuse_overwrite(d / "other.mp4", {clip}));                       // an existing non-input too
  CHECK_NOTHROW(refuse_overwrite("", {clip}));                                    // no output asked for
  CHECK_FALSE(fs::exists(d / "result.mp4"));
}
