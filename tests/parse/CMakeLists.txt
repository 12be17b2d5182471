# The face parse on drawn faces whose parts are known, and (with ../shared)
# on hand-marked regions of named frames of the shared clips.
fb_add_test(test_parse
  SOURCES test_parse.cpp synthetic_face.cpp
  SHARED_SOURCES test_parse_media.cpp
  LIBS fb_parse fb_track fb_media fb_landmarks fb_model opencv_imgproc opencv_imgcodecs)
