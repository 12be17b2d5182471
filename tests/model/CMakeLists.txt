fb_add_test(test_model
  SOURCES test_model_default.cpp test_model_file.cpp model_test_util.cpp
  SHARED_SOURCES test_model_ict.cpp
  LIBS fb_model)
