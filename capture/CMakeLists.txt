# Cameras and triggers behind one interface each (see camera.h, trigger.h).
file(GLOB _capture_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(fb_capture STATIC ${_capture_srcs})
target_include_directories(fb_capture PUBLIC ${PROJECT_SOURCE_DIR})
# libcamera 0.0.3 (libcamera_camera.cpp only) and libgpiod 1.6 (gpio_line.cpp
# only); their headers are system headers, their warnings not ours. V4L2 is
# plain syscalls (see v4l2_device.h), no libv4l2.
pkg_check_modules(LIBCAMERA REQUIRED IMPORTED_TARGET libcamera)
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
get_target_property(_lc_inc PkgConfig::LIBCAMERA INTERFACE_INCLUDE_DIRECTORIES)
set_target_properties(PkgConfig::LIBCAMERA PROPERTIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${_lc_inc}")
# FakeCamera plays video files through fb_media's VideoReader.
target_link_libraries(fb_capture PUBLIC fb_common fb_media ${OpenCV_LIBS} Threads::Threads
  PRIVATE PkgConfig::LIBCAMERA PkgConfig::GPIOD)
