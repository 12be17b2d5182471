# test_quality_identity needs the face descriptor network (share/facebooth/face_descriptor.dat,
# made by scripts/setup): it is always registered and FAILS, naming the file, when it is missing.
# test_parse_figures_media (with ../shared) makes composites of the shared clips with replay().
fb_add_test(test_quality
  SOURCES test_quality.cpp test_quality_identity.cpp test_parse_figures.cpp ../parse/synthetic_face.cpp
  SHARED_SOURCES test_parse_figures_media.cpp
  LIBS fb_quality fb_replay fb_parse fb_blend fb_landmarks ${OpenCV_LIBS})
