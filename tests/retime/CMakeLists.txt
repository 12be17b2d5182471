fb_add_test(test_retime
  SOURCES test_retime.cpp test_retime_tracked.cpp ../align/test_face.cpp
  LIBS fb_retime fb_model fb_track fb_fixtures)
