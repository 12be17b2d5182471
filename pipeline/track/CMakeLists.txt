# fb_track: the face in every frame (paper §4). See track.h.
add_library(fb_track STATIC online.cpp offline.cpp fit_frame.cpp contour.cpp track_file.cpp)
target_include_directories(fb_track PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_track PUBLIC fb_model fb_landmarks fb_media fb_common ${OpenCV_LIBS}
  PRIVATE nlohmann_json::nlohmann_json)
