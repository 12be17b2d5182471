# Media tests. ffmpeg/ffprobe (Debian package ffmpeg) are the independent
# reference: they generate inputs and measure outputs; fb_media never calls them.
fb_add_test(test_media
  SOURCES test_media.cpp test_media_vfr.cpp
  SHARED_SOURCES test_media_shared.cpp
  LIBS fb_media nlohmann_json::nlohmann_json)
# test_media_shared.cpp runs `facebooth probe`: build it first (a missing binary fails that case).
if(FACEBOOTH_HAVE_SHARED)
  add_dependencies(test_media facebooth)
endif()
