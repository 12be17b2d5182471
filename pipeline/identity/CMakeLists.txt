# fb_identity: dlib's ResNet face descriptor (who a face is) behind a pimpl,
# and the converter from face-api's TF.js port of its weights.
# face_descriptor.cpp is the only file of this stage that includes dlib.
add_library(fb_identity STATIC face_descriptor.cpp tfjs_weights.cpp descriptor.cpp)
target_include_directories(fb_identity PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_identity PUBLIC fb_common opencv_core
  PRIVATE dlib::dlib opencv_imgproc nlohmann_json::nlohmann_json)
# Under ASan + UBSan (FACEBOOTH_SANITIZE=ON) GCC 12 needs more than 15 GB to
# compile face_descriptor.cpp (dlib's DNN templates, instrumented; measured
# 2026-12-19, still growing when stopped on a 23 GB machine), so that one file
# is compiled uninstrumented: its dlib code is third-party, and every heap block
# it allocates or frees still goes through ASan's allocator. The rest of
# pipeline/identity (tfjs_weights.cpp, descriptor.cpp) stays instrumented.
if(FACEBOOTH_SANITIZE AND NOT FACEBOOTH_SANITIZE STREQUAL "thread")
  set_source_files_properties(face_descriptor.cpp PROPERTIES COMPILE_OPTIONS "-fno-sanitize=all")
endif()
