# fb_replay: the whole pipeline (track, retime, align, seam, blend, encode). See replay.h.
add_library(fb_replay STATIC replay.cpp clips.cpp frame_stream.cpp)
target_include_directories(fb_replay PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_replay PUBLIC fb_track fb_retime fb_align fb_colour fb_seam fb_blend fb_media fb_model fb_common Threads::Threads
  ${OpenCV_LIBS})
