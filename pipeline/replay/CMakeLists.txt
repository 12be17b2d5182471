# fb_replay: the whole pipeline (track, retime, align, seam, blend, encode) as
# a chain of stages. See replay.h (the contract) and stages.h (the stages).
add_library(fb_replay STATIC
  replay.cpp clips.cpp frame_stream.cpp clip_streams.cpp
  retime_stage.cpp face_region.cpp vertex_samples.cpp kept_aligned.cpp colour_stage.cpp seam_stage.cpp
  membrane_stage.cpp parse_stage.cpp blend_pass.cpp output_writer.cpp debug_observer.cpp stream_replay.cpp)
target_include_directories(fb_replay PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_replay PUBLIC fb_track fb_retime fb_align fb_colour fb_seam fb_blend fb_parse fb_quality fb_media fb_model fb_common Threads::Threads
  ${OpenCV_LIBS})
