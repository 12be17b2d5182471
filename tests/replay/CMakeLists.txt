fb_add_test(test_replay
  SOURCES test_replay.cpp
  LIBS fb_replay fb_fixtures fb_media)
