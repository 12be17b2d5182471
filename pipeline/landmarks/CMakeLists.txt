# fb_landmarks: dlib's face detector and 68-point predictor behind a pimpl.
# landmarks.cpp is the only file in the project that includes dlib.
add_library(fb_landmarks STATIC landmarks.cpp resample.cpp)
target_include_directories(fb_landmarks PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_landmarks PUBLIC fb_common ${OpenCV_LIBS} PRIVATE dlib::dlib)
