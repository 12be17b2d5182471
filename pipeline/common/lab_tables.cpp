#include "pipeline/common/lab_tables.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/lsan_interface.h>
#endif

namespace facebooth {

void prepare_lab_tables() {
  static const bool ready = [] {
#if defined(__SANITIZE_ADDRESS__)
    __lsan_disable();
#endif
    for (int depth : {CV_8U, CV_32F}) {
      cv::Mat bgr(1, 1, CV_MAKETYPE(depth, 3), depth == CV_8U ? cv::Scalar(128, 128, 128) : cv::Scalar(0.5, 0.5, 0.5));
      cv::Mat lab, back;
      cv::cvtColor(bgr, lab, cv::COLOR_BGR2Lab);
      cv::cvtColor(lab, back, cv::COLOR_Lab2BGR);
    }
#if defined(__SANITIZE_ADDRESS__)
    __lsan_enable();
#endif
    return true;
  }();
  (void)ready;
}

}  // namespace facebooth
