fb_add_test(test_landmarks SOURCES test_landmarks.cpp test_resample.cpp test_cascade.cpp LIBS fb_landmarks fb_fixtures dlib::dlib)
