# The two programs. Both are thin: every subcommand lives in cmd_<name>.cpp and
# calls the pipeline libraries; faceboothd is a state machine over the same calls.
file(GLOB _cmds CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
add_executable(facebooth facebooth_main.cpp ${_cmds})
target_link_libraries(facebooth PRIVATE fb_common CLI11::CLI11 nlohmann_json::nlohmann_json ${FACEBOOTH_LIBS})

add_executable(faceboothd faceboothd_main.cpp)
target_link_libraries(faceboothd PRIVATE fb_common CLI11::CLI11)

install(TARGETS facebooth faceboothd RUNTIME DESTINATION bin)
