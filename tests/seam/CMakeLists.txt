fb_add_test(test_seam
  SOURCES test_seam_mincut.cpp
  LIBS fb_seam)
