# The two programs. Both are thin: every subcommand lives in cmd_<name>.cpp and
# calls the pipeline libraries; faceboothd is a state machine over the same calls.
# fb_batch (firmware-app/batch): `facebooth batch` — the shot manifest, the
# results file, the local workers and the Slurm array script; also linked by tests/batch.
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)  # input hashes (results.cpp)
file(GLOB _batch_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/batch/*.cpp)
add_library(fb_batch STATIC ${_batch_srcs})
target_include_directories(fb_batch PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_batch PUBLIC fb_replay fb_quality fb_track fb_media fb_common nlohmann_json::nlohmann_json
  PRIVATE tomlplusplus::tomlplusplus PkgConfig::XXHASH)

file(GLOB _cmds CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
add_executable(facebooth facebooth_main.cpp ${_cmds})
target_link_libraries(facebooth PRIVATE fb_batch fb_common CLI11::CLI11 nlohmann_json::nlohmann_json ${FACEBOOTH_LIBS})

# faceboothd: main + the daemon library (firmware-app/daemon: config, job
# records, status, recorder, state machine), also linked by tests/daemon and
# bench_daemon.
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
# GET /status (daemon/status_server.cpp): Debian's cpp-httplib, a compiled library.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# The result screen's QR code of the share link (daemon/share.cpp): Debian's libqrencode.
pkg_check_modules(QRENCODE REQUIRED IMPORTED_TARGET libqrencode)
file(GLOB _daemon_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/daemon/*.cpp)
add_library(fb_daemon STATIC ${_daemon_srcs})
target_include_directories(fb_daemon PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_daemon PUBLIC fb_replay fb_quality fb_track fb_capture fb_media fb_common
  nlohmann_json::nlohmann_json PRIVATE tomlplusplus::tomlplusplus PkgConfig::SYSTEMD PkgConfig::HTTPLIB PkgConfig::QRENCODE PkgConfig::GST Threads::Threads
  opencv_imgcodecs opencv_imgproc)
add_executable(faceboothd faceboothd_main.cpp)
target_link_libraries(faceboothd PRIVATE fb_daemon fb_common CLI11::CLI11 PkgConfig::SYSTEMD ${FACEBOOTH_LIBS})

install(TARGETS facebooth faceboothd RUNTIME DESTINATION bin)
