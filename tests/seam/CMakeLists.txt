fb_add_test(test_seam
  SOURCES test_seam_mincut.cpp test_seam_loops.cpp test_seam_face.cpp test_seam_window.cpp seam_test_util.cpp
  LIBS fb_seam fb_colour fb_model)
