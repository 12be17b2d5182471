add_library(fb_common STATIC error.cpp progress.cpp paths.cpp atomic_file.cpp same_file.cpp timestamp.cpp lab_tables.cpp
            malloc_arenas.cpp)
target_include_directories(fb_common PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(fb_common PRIVATE
  FACEBOOTH_SOURCE_CACHE_DIR="${FACEBOOTH_CACHE_DIR}"
  FACEBOOTH_INSTALL_PREFIX="${CMAKE_INSTALL_PREFIX}")
target_link_libraries(fb_common PUBLIC Threads::Threads PRIVATE opencv_core opencv_imgproc)
