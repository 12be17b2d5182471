add_library(fb_align STATIC align.cpp masks.cpp mesh_field.cpp preview.cpp raster.cpp)
target_include_directories(fb_align PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_align PUBLIC fb_model fb_common Eigen3::Eigen opencv_core opencv_imgproc)
