# The kiosk page in a real browser (test_kiosk_browser.py): Debian's chromium
# headless with chromium-driver and python3-selenium (scripts/setup installs
# them); skipped, with a message, when they are missing. Screenshots of each
# step land in build/test-output/kiosk/.
find_program(FACEBOOTH_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT FACEBOOTH_DEBIAN_PYTHON)
  find_program(FACEBOOTH_DEBIAN_PYTHON python3)
endif()
add_test(NAME kiosk_browser
  COMMAND ${FACEBOOTH_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_kiosk_browser.py
    --bin ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} --share ${FACEBOOTH_BUILD_SHARE}
    --out ${CMAKE_BINARY_DIR}/test-output/kiosk --work ${CMAKE_BINARY_DIR}/test-work/kiosk)
set_tests_properties(kiosk_browser PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600
  ENVIRONMENT "FACEBOOTH_CACHE_DIR=${FACEBOOTH_CACHE_DIR}")
