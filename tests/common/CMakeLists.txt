fb_add_test(test_common SOURCES test_common.cpp LIBS fb_common)
