# System integration. Today: the udev rules that give the flockd group the Crazyradio
# dongles; the service unit, sysusers and tmpfiles entries come with the streaming daemon.
include(GNUInstallDirs)
install(FILES 70-flockd-crazyradio.rules DESTINATION lib/udev/rules.d)
