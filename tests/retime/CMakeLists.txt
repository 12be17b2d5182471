fb_add_test(test_retime
  SOURCES test_retime.cpp ../align/test_face.cpp
  LIBS fb_retime fb_model)
