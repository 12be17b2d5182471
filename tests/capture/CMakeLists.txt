fb_add_test(test_capture
  SOURCES test_fake_camera.cpp test_fake_camera_faults.cpp test_fake_trigger.cpp test_capture_spec.cpp
  LIBS fb_capture)
