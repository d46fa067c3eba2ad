# System integration: the service unit, its user and directories, udev rules for the
# dongles, and the example config in /etc/flockd. Install with the prefix systemd and udev
# read (docs/operations.md):  cmake --install build --prefix /usr
include(GNUInstallDirs)

# udev only reads /usr/lib/udev/rules.d (and /etc, /run), not /usr/local.
install(FILES 70-flockd-crazyradio.rules DESTINATION lib/udev/rules.d)
install(FILES flockd.sysusers DESTINATION lib/sysusers.d RENAME flockd.conf)
install(FILES flockd.tmpfiles DESTINATION lib/tmpfiles.d RENAME flockd.conf)
# The shipped config stays available next to the operations guide once /etc has an edited one.
install(FILES flockd.yaml ${PROJECT_SOURCE_DIR}/docs/operations.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR})

# flockd.service and /etc/flockd/flockd.yaml at install time (install.cmake), so their paths
# follow `cmake --install --prefix`, not only the configured prefix. BINDIR must match where
# daemon/CMakeLists.txt installs flockd (tests/systemd checks the installed ExecStart).
install(CODE "
  set(FLOCKD_SYSTEMD_DIR \"${CMAKE_CURRENT_SOURCE_DIR}\")
  set(FLOCKD_INSTALL_BINDIR \"${CMAKE_INSTALL_BINDIR}\")
  set(FLOCKD_INSTALL_SYSCONFDIR \"${CMAKE_INSTALL_SYSCONFDIR}\")
  set(FLOCKD_INSTALL_DOCDIR \"${CMAKE_INSTALL_DOCDIR}\")")
install(SCRIPT install.cmake)
