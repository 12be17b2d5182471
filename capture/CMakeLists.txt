# Cameras and triggers behind one interface each (see camera.h, trigger.h).
file(GLOB _capture_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(_capture_srcs)
  add_library(fb_capture STATIC ${_capture_srcs})
  target_include_directories(fb_capture PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(fb_capture PUBLIC fb_common ${OpenCV_LIBS} Threads::Threads)
  # FakeCamera plays video files through fb_media's VideoReader. Until
  # pipeline/media is built, fb_capture still builds and fakes read image
  # folders only (FACEBOOTH_CAPTURE_HAVE_MEDIA tells the code and the tests).
  if(TARGET fb_media)
    target_link_libraries(fb_capture PUBLIC fb_media)
    target_compile_definitions(fb_capture PUBLIC FACEBOOTH_CAPTURE_HAVE_MEDIA)
  else()
    message(STATUS "facebooth: no fb_media target: fb_capture's fake camera reads image folders only")
  endif()
endif()
