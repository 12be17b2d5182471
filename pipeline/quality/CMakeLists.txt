# fb_quality: how believable a composite is — identity, artefacts, seam
# visibility, flicker, PSNR, and the parse's fault figures. See quality.h.
add_library(fb_quality STATIC quality.cpp evaluate.cpp parse_figures.cpp parse_meter.cpp)
target_include_directories(fb_quality PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_quality PUBLIC fb_identity fb_blend fb_track fb_model fb_parse fb_common
  nlohmann_json::nlohmann_json opencv_core PRIVATE fb_seam fb_align fb_media opencv_imgproc opencv_imgcodecs)
