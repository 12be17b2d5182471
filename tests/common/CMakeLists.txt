fb_add_test(test_common SOURCES test_common.cpp test_same_file.cpp LIBS fb_common)
