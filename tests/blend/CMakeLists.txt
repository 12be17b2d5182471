fb_add_test(test_blend
  SOURCES test_mvc.cpp test_blend_frame.cpp test_metrics.cpp test_classic_swap.cpp
  LIBS fb_blend fb_fixtures)
