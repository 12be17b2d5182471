# fb_parse: what each pixel of a face's neighbourhood is (skin, brows, eyes,
# lips, mouth, hair, facial hair, glasses, occluders) from a per-clip colour
# model seeded by the tracked mesh (see parse.h).
add_library(fb_parse STATIC canvas.cpp colour_model.cpp parse_frame.cpp draw.cpp layers.cpp)
target_include_directories(fb_parse PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_parse PUBLIC fb_model fb_common Eigen3::Eigen opencv_core PRIVATE fb_blend opencv_imgproc opencv_imgcodecs opencv_photo)
