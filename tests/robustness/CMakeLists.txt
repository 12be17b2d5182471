# The bad-input suite drives the real binaries (facebooth, faceboothd) on
# malformed inputs it generates (facebooth-fixture, ffmpeg) at test time.
pkg_check_modules(ROBUST_XXHASH REQUIRED IMPORTED_TARGET libxxhash)
fb_add_test(test_bad_inputs
  SOURCES test_bad_inputs.cpp run_tool.cpp
  LIBS fb_common nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs PkgConfig::ROBUST_XXHASH)
add_dependencies(test_bad_inputs facebooth faceboothd facebooth-fixture)
