# Identity tests. The twin is tfjs_reference.cpp: face-api's TF.js forward pass
# in plain double loops over the TF.js tensors, sharing no code with the stage.
fb_add_test(test_identity
  SOURCES test_identity_convert.cpp test_identity_photos.cpp tfjs_reference.cpp
  SHARED_SOURCES test_identity_shared.cpp
  LIBS fb_identity fb_landmarks fb_media nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc)
