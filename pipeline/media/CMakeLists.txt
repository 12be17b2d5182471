# fb_media: probe, decode, encode (see media.h). GStreamer does discovery,
# demuxing and encoding; OpenCV's FFmpeg backend does decoding.
add_library(fb_media STATIC
  probe.cpp
  mp4_boxes.cpp
  gst_util.cpp
  video_reader.cpp
  video_writer.cpp
  audio_track.cpp)
target_link_libraries(fb_media
  PUBLIC fb_common ${OpenCV_LIBS}
  PRIVATE PkgConfig::GST)
