# CPack pre-build script (package.cmake): the staged package holds exactly the
# files below, and every face model in it was built from the default source
# (MediaPipe's mesh). Anything else — the ICT model from ../shared or a model,
# track or clip made from it, a test's output left in build/share — stops the
# package with one line naming the file.
cmake_minimum_required(VERSION 3.25)  # run by cpack or `cmake -P`: today's policies
set(_allowed
  etc/facebooth/faceboothd.toml
  usr/bin/facebooth
  usr/bin/faceboothd
  usr/lib/systemd/system/faceboothd.service
  usr/lib/sysusers.d/facebooth.conf
  usr/lib/udev/rules.d/60-facebooth.rules
  usr/share/doc/facebooth/changelog.Debian.gz
  usr/share/doc/facebooth/copyright
  usr/share/doc/facebooth/daemon.md
  usr/share/facebooth/default.fbm
  usr/share/facebooth/face_descriptor.dat
  usr/share/facebooth/kiosk/index.html)
get_filename_component(_stage "${CPACK_TEMPORARY_INSTALL_DIRECTORY}" ABSOLUTE)
if(NOT IS_DIRECTORY "${_stage}")
  message(FATAL_ERROR "check_payload: no staging folder (CPACK_TEMPORARY_INSTALL_DIRECTORY='${_stage}')")
endif()
file(GLOB_RECURSE _files RELATIVE "${_stage}" LIST_DIRECTORIES false "${_stage}/*")
if(NOT _files)
  message(FATAL_ERROR "check_payload: nothing staged in ${_stage}")
endif()
foreach(f ${_files})
  if(NOT f IN_LIST _allowed)
    message(FATAL_ERROR "${_stage}/${f}: not a file the facebooth package may carry (packaging/check_payload.cmake)")
  endif()
endforeach()
foreach(f ${_allowed})
  if(NOT EXISTS "${_stage}/${f}")
    message(FATAL_ERROR "${_stage}/${f}: missing from the package (default model and descriptor: run scripts/setup)")
  endif()
endforeach()
# A model file: "FBMODEL\0", version, sizes, then its JSON header with "source"
# (binary: searched as hex, at byte boundaries).
string(HEX "\"source\":\"default: MediaPipe" _default_hex)
string(HEX "\"source\":\"ict" _ict_hex)
function(_find_bytes hex needle out)
  set(_from 0)
  set(${out} -1 PARENT_SCOPE)
  while(TRUE)
    string(SUBSTRING "${hex}" ${_from} -1 _rest)
    string(FIND "${_rest}" "${needle}" _p)
    if(_p LESS 0)
      return()
    endif()
    math(EXPR _at "${_from} + ${_p}")
    math(EXPR _odd "${_at} % 2")
    if(_odd EQUAL 0)
      set(${out} ${_at} PARENT_SCOPE)
      return()
    endif()
    math(EXPR _from "${_at} + 1")
  endwhile()
endfunction()
file(GLOB_RECURSE _models "${_stage}/*.fbm")
foreach(m ${_models})
  file(READ "${m}" _head LIMIT 65536 HEX)
  _find_bytes("${_head}" "${_default_hex}" _default)
  _find_bytes("${_head}" "${_ict_hex}" _ict)
  if(_default LESS 0 OR NOT _ict LESS 0)
    message(FATAL_ERROR "${m}: face model not built from the default source (only the MediaPipe-based default model may ship; never the ICT model or anything derived from it)")
  endif()
endforeach()
message(STATUS "check_payload: ${CMAKE_CURRENT_LIST_FILE}: ${_stage}: allowed files only, default model only")
