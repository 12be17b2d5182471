# fb_blend: mesh membrane blending (§6), the classic-swap comparator, and the
# image metrics of `facebooth eval` (see blend.h).
add_library(fb_blend STATIC mvc.cpp blend_frame.cpp draw.cpp classic_swap.cpp metrics.cpp)
target_include_directories(fb_blend PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fb_blend PUBLIC fb_align fb_model fb_common Eigen3::Eigen opencv_core opencv_imgproc
  PRIVATE opencv_video opencv_photo)
