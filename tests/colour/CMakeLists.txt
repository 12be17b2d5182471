fb_add_test(test_colour
  SOURCES test_colour.cpp
  LIBS fb_colour fb_blend fb_align fb_model)
