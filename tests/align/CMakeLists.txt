fb_add_test(test_align
  SOURCES test_align.cpp test_masks.cpp test_face.cpp test_cover_scale.cpp
  LIBS fb_align fb_model opencv_imgcodecs)
