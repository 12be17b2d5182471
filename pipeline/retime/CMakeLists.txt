add_library(fb_retime STATIC retime.cpp plot.cpp)
target_include_directories(fb_retime PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_retime PUBLIC fb_common Eigen3::Eigen opencv_core opencv_imgproc)
