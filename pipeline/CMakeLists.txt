# One folder a stage. `common` first: the value types and errors every stage uses.
add_subdirectory(common)
file(GLOB _stages LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT _stages)
foreach(s ${_stages})
  if(NOT s STREQUAL "common" AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${s}/CMakeLists.txt)
    add_subdirectory(${s})
  endif()
endforeach()
