# Benchmarks: each program prints one JSON object per line:
#   {"bench": "...", "metric": "...", "value": <number>, "unit": "...", ...context}
# They are not tests; run them by hand or from scripts/bench.
file(GLOB _benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(b ${_benches})
  get_filename_component(n ${b} NAME_WE)
  add_executable(${n} ${b})
  target_link_libraries(${n} PRIVATE fb_common nlohmann_json::nlohmann_json ${FACEBOOTH_LIBS})
endforeach()
# bench_daemon, bench_soak and bench_preview drive the daemon library (firmware-app/daemon) and the fixtures.
foreach(b bench_daemon bench_soak bench_preview)
  if(TARGET ${b})
    target_link_libraries(${b} PRIVATE fb_daemon fb_fixtures)
  endif()
endforeach()
# bench_track, bench_replay, bench_quality, bench_batch and bench_preview read ../shared/media clips by default.
foreach(b bench_track bench_replay bench_quality bench_batch bench_preview)
  if(TARGET ${b})
    target_compile_definitions(${b} PRIVATE FACEBOOTH_BENCH_SHARED="${FACEBOOTH_SHARED_DIR}")
  endif()
endforeach()
