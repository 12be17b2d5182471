# libFuzzer targets for every parser facebooth owns (FACEBOOTH_FUZZ=ON, clang
# only; the root CMakeLists.txt instruments the whole build with
# -fsanitize=fuzzer-no-link,address,undefined). scripts/fuzz configures,
# builds and runs them. make_seeds writes the seed corpora.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "FACEBOOTH_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()

add_library(fb_fuzz_util STATIC tiny_model.cpp)
target_include_directories(fb_fuzz_util PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_fuzz_util PUBLIC fb_model fb_common)

set(FACEBOOTH_FUZZ_TARGETS)
function(fb_add_fuzzer name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE fb_fuzz_util ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set(FACEBOOTH_FUZZ_TARGETS ${FACEBOOTH_FUZZ_TARGETS} ${name} PARENT_SCOPE)
endfunction()

pkg_check_modules(FUZZ_XXHASH REQUIRED IMPORTED_TARGET libxxhash)
fb_add_fuzzer(fuzz_model_file fb_model PkgConfig::FUZZ_XXHASH)
fb_add_fuzzer(fuzz_mediapipe_mesh fb_model)
fb_add_fuzzer(fuzz_track_file fb_track)
fb_add_fuzzer(fuzz_keyframes fb_track)
fb_add_fuzzer(fuzz_mp4_boxes fb_media PkgConfig::GST)
fb_add_fuzzer(fuzz_tfjs_manifest fb_identity)
fb_add_fuzzer(fuzz_specs fb_capture)
fb_add_fuzzer(fuzz_config fb_daemon)
fb_add_fuzzer(fuzz_job_record fb_daemon)
fb_add_fuzzer(fuzz_http_request fb_daemon)

add_executable(make_seeds make_seeds.cpp)
target_link_libraries(make_seeds PRIVATE fb_fuzz_util fb_track fb_media fb_daemon)
target_compile_definitions(make_seeds PRIVATE FACEBOOTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_custom_target(fuzz_all DEPENDS ${FACEBOOTH_FUZZ_TARGETS} make_seeds)
