# The .deb (packaging/package.cmake): built from this tree with cpack and
# checked (tests/package/check_deb.sh: contents, control, maintainer scripts,
# the packaged model, the payload guard, lintian when installed).
add_test(NAME package_deb
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_deb.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR}
    ${CMAKE_BINARY_DIR}/test-work/package)
set_tests_properties(package_deb PROPERTIES TIMEOUT 600)
