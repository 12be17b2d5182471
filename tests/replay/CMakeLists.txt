fb_add_test(test_replay
  SOURCES test_replay.cpp test_no_overwrite.cpp test_timing.cpp test_frame_stream.cpp test_stages.cpp test_stream_replay.cpp
  SHARED_SOURCES test_replay_real.cpp
  LIBS fb_replay fb_fixtures fb_media fb_daemon)
