# fb_identity: dlib's ResNet face descriptor (who a face is) behind a pimpl,
# and the converter from face-api's TF.js port of its weights.
# face_descriptor.cpp is the only file of this stage that includes dlib.
add_library(fb_identity STATIC face_descriptor.cpp tfjs_weights.cpp descriptor.cpp)
target_include_directories(fb_identity PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_identity PUBLIC fb_common opencv_core
  PRIVATE dlib::dlib opencv_imgproc nlohmann_json::nlohmann_json)
