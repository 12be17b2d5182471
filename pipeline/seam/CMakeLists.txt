add_library(fb_seam STATIC seam_energy.cpp seam_graph.cpp seam_loops.cpp seam_metrics.cpp seam_window.cpp)
target_include_directories(fb_seam PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_seam PUBLIC fb_model fb_common Eigen3::Eigen opencv_core opencv_imgproc PRIVATE dlib::dlib)
