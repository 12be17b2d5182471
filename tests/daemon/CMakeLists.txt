fb_add_test(test_daemon
  SOURCES test_daemon_config.cpp test_daemon_run.cpp test_systemd_unit.cpp daemon_test_util.cpp booth.cpp
          test_daemon_faults.cpp test_daemon_signals.cpp
  SHARED_SOURCES test_daemon_shared.cpp
  LIBS fb_daemon fb_fixtures fb_replay fb_media)
# The integration tests run the real binary.
add_dependencies(test_daemon faceboothd)
# Security (status endpoint, socket modes, safe names, job records): quick, apart from the big suite.
fb_add_test(test_daemon_security
  SOURCES test_daemon_security.cpp daemon_test_util.cpp
  LIBS fb_daemon fb_fixtures fb_replay fb_media)
# The kiosk routes (firmware-app/daemon/kiosk.h) on a loopback server with a fake camera, the live
# composite preview (composite_preview.h; with ../shared its face parse on real clips); journal lines.
fb_add_test(test_kiosk
  SOURCES test_kiosk.cpp test_composite_preview.cpp test_journal.cpp daemon_test_util.cpp
  SHARED_SOURCES test_composite_preview_shared.cpp
  LIBS fb_daemon fb_fixtures fb_replay fb_media)
# Privacy: the [privacy] retention purge and "delete my video" (retention.h, a SIGKILL mid-purge),
# the share links, their QR code (read back with zbarimg when installed) and the LAN listener (share.h).
fb_add_test(test_privacy
  SOURCES test_retention.cpp test_share.cpp daemon_test_util.cpp booth.cpp
  LIBS fb_daemon fb_fixtures fb_replay fb_media)
add_dependencies(test_privacy faceboothd)
