fb_add_test(test_capture
  SOURCES test_fake_camera.cpp test_fake_camera_faults.cpp test_fake_trigger.cpp test_capture_spec.cpp
          test_v4l2_camera.cpp test_gpio.cpp test_socket_trigger.cpp
  LIBS fb_capture)
