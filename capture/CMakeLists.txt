# Cameras and triggers behind one interface each (see camera.h, trigger.h).
file(GLOB _capture_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(fb_capture STATIC ${_capture_srcs})
target_include_directories(fb_capture PUBLIC ${PROJECT_SOURCE_DIR})
# FakeCamera plays video files through fb_media's VideoReader.
target_link_libraries(fb_capture PUBLIC fb_common fb_media ${OpenCV_LIBS} Threads::Threads)
