fb_add_test(test_track
  SOURCES test_track_fixtures.cpp test_track_file.cpp
  SHARED_SOURCES test_track_media.cpp
  LIBS fb_track fb_fixtures fb_media)
