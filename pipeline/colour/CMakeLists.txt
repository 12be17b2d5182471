# fb_colour: robust colour samples on the mesh and the colour/lighting
# transfer before the seam (see colour.h).
add_library(fb_colour STATIC colour.cpp)
target_include_directories(fb_colour PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_colour PUBLIC fb_align fb_model fb_common Eigen3::Eigen opencv_core opencv_imgproc)
