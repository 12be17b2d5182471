cmake_minimum_required(VERSION 3.25)
project(facebooth VERSION 0.1.0 LANGUAGES CXX)

# facebooth: Video Face Replacement (Dale et al. 2011) as an appliance.
# One library per pipeline stage (pipeline/<stage>), capture/ for devices,
# firmware-app/ for the two programs. See README.md.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(FACEBOOTH_WERROR "Treat warnings as errors" OFF)
# FACEBOOTH_SANITIZE: OFF, ON (= address: ASan + UBSan) or thread (TSan). scripts/sanitize builds both.
set(FACEBOOTH_SANITIZE OFF CACHE STRING "OFF, ON/address (ASan + UBSan) or thread (TSan)")
option(FACEBOOTH_FUZZ "Build the libFuzzer targets in fuzz/ (clang; instruments everything for ASan+UBSan; see scripts/fuzz)" OFF)
set(FACEBOOTH_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH
    "Folder with face-data/ and media/ (optional; tests that need it are registered only when it exists)")
set(FACEBOOTH_CACHE_DIR "${CMAKE_SOURCE_DIR}/.cache" CACHE PATH
    "Where scripts/setup puts what it fetched from the package registries (photos, MediaPipe mesh)")

# Build tree mirrors the install tree: bin/ and share/facebooth/.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(FACEBOOTH_BUILD_SHARE ${CMAKE_BINARY_DIR}/share/facebooth)
file(MAKE_DIRECTORY ${FACEBOOTH_BUILD_SHARE})

add_compile_options(-Wall -Wextra -Wpedantic)
if(FACEBOOTH_WERROR)
  add_compile_options(-Werror)
endif()
if(FACEBOOTH_FUZZ)
  # Coverage for libFuzzer in every library; the fuzz targets link -fsanitize=fuzzer.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(FACEBOOTH_SANITIZE STREQUAL "thread")
  # Every program links the TSan runtime; only the code that makes threads is
  # instrumented (FACEBOOTH_TSAN_TARGETS, at the end): capture/ (LED, triggers),
  # the daemon (recorder and its tracker queue, status, watchdog, server, the
  # kiosk's live composite preview),
  # faceboothd, replay (its decoding thread and two workers) and the tests.
  # The other pipeline libraries make no threads and are compiled as in a
  # normal build (ccache hits), like the system libraries.
  add_link_options(-fsanitize=thread)
  set(FACEBOOTH_TSAN_OPTIONS -fsanitize=thread -fno-omit-frame-pointer -Wno-maybe-uninitialized)
elseif(FACEBOOTH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # ASan instrumentation makes GCC 12 report false "maybe-uninitialized" in
  # Catch2's main; the plain build keeps the warning (it found a real bug).
  add_compile_options(-Wno-maybe-uninitialized)
endif()

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio video calib3d photo)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(dlib REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(Catch2 2 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(GST REQUIRED IMPORTED_TARGET gstreamer-1.0 gstreamer-app-1.0 gstreamer-pbutils-1.0)

# Third-party headers are system headers: their warnings are not ours.
foreach(t opencv_core dlib::dlib Eigen3::Eigen)
  if(TARGET ${t})
    get_target_property(_inc ${t} INTERFACE_INCLUDE_DIRECTORIES)
    if(_inc)
      set_target_properties(${t} PROPERTIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${_inc}")
    endif()
  endif()
endforeach()
include_directories(SYSTEM ${OpenCV_INCLUDE_DIRS})

set(FACEBOOTH_DLIB_LANDMARKS "/usr/share/dlib/shape_predictor_68_face_landmarks.dat" CACHE FILEPATH
    "dlib's 68-point shape predictor (package libdlib-data)")

if(EXISTS "${FACEBOOTH_SHARED_DIR}/face-data/ict/header.json")
  set(FACEBOOTH_HAVE_SHARED ON)
  message(STATUS "facebooth: ../shared found at ${FACEBOOTH_SHARED_DIR}: ICT-model and real-media tests are registered")
else()
  set(FACEBOOTH_HAVE_SHARED OFF)
  message(STATUS "facebooth: no ../shared at ${FACEBOOTH_SHARED_DIR}: ICT-model and real-media tests are NOT registered")
endif()

# Every stage folder with a CMakeLists.txt is a library (fb_<stage>).
add_subdirectory(pipeline)
add_subdirectory(capture)
add_subdirectory(fixtures)
# Every fb_* library that exists; the programs and benches link them all.
set(FACEBOOTH_LIBS)
foreach(lib fb_media fb_landmarks fb_identity fb_model fb_track fb_align fb_colour fb_retime fb_seam fb_blend fb_replay fb_quality fb_parse fb_capture fb_fixtures)
  if(TARGET ${lib})
    list(APPEND FACEBOOTH_LIBS ${lib})
  endif()
endforeach()
add_subdirectory(firmware-app)
if(FACEBOOTH_FUZZ)
  add_subdirectory(fuzz)
endif()
add_subdirectory(bench)

enable_testing()
add_subdirectory(tests)

if(FACEBOOTH_SANITIZE STREQUAL "thread")
  set(FACEBOOTH_TSAN_TARGETS fb_capture fb_daemon faceboothd fb_catch_main test_capture test_daemon
    test_daemon_security test_kiosk test_privacy fb_replay test_replay)
  foreach(t ${FACEBOOTH_TSAN_TARGETS})
    if(TARGET ${t})
      target_compile_options(${t} PRIVATE ${FACEBOOTH_TSAN_OPTIONS})
    endif()
  endforeach()
endif()

# share/facebooth: the default model and face descriptor (made by scripts/setup
# in the build tree) and the kiosk page — named one by one, so that nothing
# else a build or test leaves in build/share is ever installed or packaged.
configure_file(firmware-app/kiosk/index.html ${FACEBOOTH_BUILD_SHARE}/kiosk/index.html COPYONLY)
install(FILES ${FACEBOOTH_BUILD_SHARE}/default.fbm ${FACEBOOTH_BUILD_SHARE}/face_descriptor.dat
        DESTINATION share/facebooth OPTIONAL)
install(FILES ${FACEBOOTH_BUILD_SHARE}/kiosk/index.html DESTINATION share/facebooth/kiosk)
# The Debian package (packaging/package.cmake): `ninja -C build package`.
include(packaging/package.cmake)
