# Catch2 2 tests, one executable per area (tests/<area>/), registered in CTest
# test case by test case. Tests that need ../shared are registered only when
# it exists (see FACEBOOTH_HAVE_SHARED in the root CMakeLists.txt).
include(Catch)

add_library(fb_catch_main STATIC catch_main.cpp)
target_link_libraries(fb_catch_main PUBLIC Catch2::Catch2)

# fb_add_test(<name> SOURCES ... LIBS ... [SHARED_SOURCES ...])
#   SHARED_SOURCES are compiled in only when ../shared exists.
function(fb_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;SHARED_SOURCES" ${ARGN})
  set(srcs ${T_SOURCES})
  if(FACEBOOTH_HAVE_SHARED)
    list(APPEND srcs ${T_SHARED_SOURCES})
  endif()
  add_executable(${name} ${srcs})
  target_link_libraries(${name} PRIVATE fb_catch_main ${T_LIBS})
  target_compile_definitions(${name} PRIVATE
    FACEBOOTH_SHARED_DIR="${FACEBOOTH_SHARED_DIR}"
    FACEBOOTH_CACHE_DIR="${FACEBOOTH_CACHE_DIR}"
    FACEBOOTH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
    FACEBOOTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    FACEBOOTH_DLIB_LANDMARKS="${FACEBOOTH_DLIB_LANDMARKS}")
  catch_discover_tests(${name} TEST_PREFIX "${name}: "
    PROPERTIES ENVIRONMENT "FACEBOOTH_DATA_DIR=${FACEBOOTH_BUILD_SHARE}")
endfunction()

file(GLOB _areas LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT _areas)
foreach(a ${_areas})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${a}/CMakeLists.txt)
    add_subdirectory(${a})
  endif()
endforeach()

# No test name may hold a ';' (see the script).
add_test(NAME test_names_have_no_semicolon COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_test_names.sh ${CMAKE_CURRENT_SOURCE_DIR})
