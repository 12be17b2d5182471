# The Debian package: `cpack -G DEB --config build/CPackConfig.cmake` (or
# `ninja -C build package`) writes build/facebooth_<version>-1_<arch>.deb with
#   /usr/bin/facebooth, /usr/bin/faceboothd            (stripped)
#   /usr/share/facebooth/default.fbm, face_descriptor.dat (what scripts/setup built)
#   /usr/share/facebooth/kiosk/index.html              (the kiosk page faceboothd serves)
#   /usr/lib/systemd/system/faceboothd.service, /usr/lib/sysusers.d/facebooth.conf,
#   /usr/lib/udev/rules.d/60-facebooth.rules, /etc/facebooth/faceboothd.toml (a conffile),
#   /usr/share/doc/facebooth/{copyright,changelog.Debian.gz,daemon.md}
# and maintainer scripts (packaging/debian/) that create the user and groups
# (systemd-sysusers), reload udev and systemd, and stop the service on removal.
# The system-integration files are the EXCLUDE_FROM_ALL component "service":
# `cmake --install build --prefix /usr/local` (scripts/setup) never writes
# /etc or the system's unit folders; only the package carries them.
# packaging/check_payload.cmake runs before the archive is made and refuses
# any file not on its list and any face model not built from the default
# source — the ICT model (../shared) or anything made from it can never ship.

set(_svc ${PROJECT_SOURCE_DIR}/systemd)
install(FILES ${_svc}/faceboothd.service DESTINATION lib/systemd/system COMPONENT service EXCLUDE_FROM_ALL)
install(FILES ${_svc}/facebooth.sysusers.conf DESTINATION lib/sysusers.d RENAME facebooth.conf
        COMPONENT service EXCLUDE_FROM_ALL)
install(FILES ${_svc}/60-facebooth.rules DESTINATION lib/udev/rules.d COMPONENT service EXCLUDE_FROM_ALL)
install(FILES ${_svc}/faceboothd.toml DESTINATION /etc/facebooth COMPONENT service EXCLUDE_FROM_ALL)
install(FILES ${PROJECT_SOURCE_DIR}/docs/daemon.md ${CMAKE_CURRENT_LIST_DIR}/debian/copyright
        DESTINATION share/doc/facebooth COMPONENT service EXCLUDE_FROM_ALL)
# Debian wants the changelog gzip -9n (no name, no time stamp: reproducible).
set(_changelog ${CMAKE_BINARY_DIR}/packaging/changelog.Debian.gz)
add_custom_command(OUTPUT ${_changelog}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/packaging
  COMMAND gzip -9n -c ${CMAKE_CURRENT_LIST_DIR}/debian/changelog > ${_changelog}
  DEPENDS ${CMAKE_CURRENT_LIST_DIR}/debian/changelog VERBATIM)
add_custom_target(package_changelog ALL DEPENDS ${_changelog})
install(FILES ${_changelog} DESTINATION share/doc/facebooth COMPONENT service EXCLUDE_FROM_ALL)

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME facebooth)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_DEBIAN_PACKAGE_RELEASE 1)  # 0.1.0-1: packaging revision 1 (debian/changelog)
set(CPACK_PACKAGE_CONTACT "facebooth maintainers <facebooth@example.org>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "video face replacement booth (Dale et al. 2011)")
# The extended description (CPack puts the summary above it and indents each line).
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "faceboothd records a take from a camera at the press of a button, tracks the
face while recording and composites it into a prepared target video; a kiosk
page (faceboothd's loopback HTTP server) shows the live preview, countdown,
progress and the result. facebooth is the command-line tool (prepare, replay,
eval, track, model).")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION video)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# Run-time needs that no shared library shows: the landmark predictor, the
# GStreamer elements media I/O uses (qtdemux/mp4mux: good; h264parse: bad;
# x264enc: ugly; avenc_aac/avdec_h264: libav), systemd-sysusers and udevadm.
set(CPACK_DEBIAN_PACKAGE_DEPENDS
  "libdlib-data, gstreamer1.0-plugins-base, gstreamer1.0-plugins-good, gstreamer1.0-plugins-bad, gstreamer1.0-plugins-ugly, gstreamer1.0-libav, systemd, udev")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "gstreamer1.0-alsa")
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "chromium")
set(CPACK_STRIP_FILES bin/facebooth bin/faceboothd)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
  ${CMAKE_CURRENT_LIST_DIR}/debian/conffiles ${CMAKE_CURRENT_LIST_DIR}/debian/postinst
  ${CMAKE_CURRENT_LIST_DIR}/debian/prerm ${CMAKE_CURRENT_LIST_DIR}/debian/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
# The whole project (bin/, share/facebooth) and the "service" component.
set(CPACK_INSTALL_CMAKE_PROJECTS "${CMAKE_BINARY_DIR};facebooth;ALL;/;${CMAKE_BINARY_DIR};facebooth;service;/")
set(CPACK_PRE_BUILD_SCRIPTS ${CMAKE_CURRENT_LIST_DIR}/check_payload.cmake)
include(CPack)
