# flockd, the station: the flight planner (--dry-run), the mission state machine, the
# station (radios, links, telemetry, streaming tick), its event loop, the control socket,
# the flight recorder and report, sd_notify. flockctl, the client.
find_package(Boost 1.74 REQUIRED)
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)

add_library(flockd_daemon STATIC
  flight_planner.cpp
  # the only sources that know the simulator (sim/): how a config becomes mock radios and
  # simulated drones (the station's SimulatedSwarm), and the dry-run flight on them
  mock_swarm.cpp
  sim_flight.cpp
  # the mission state machine and the VC's time scaling
  vc_clock.cpp
  mission.cpp
  reshape_planner.cpp
  settle_tracker.cpp
  # the flight phase compiled into onboard trajectories (stream.mode onboard)
  onboard_flight.cpp
  # the station: radios, links, telemetry, the tick; recording and lateness
  station.cpp
  reference_setpoint.cpp
  # motion capture to the drones' air (positioning.source: external)
  pose_forwarder.cpp
  marker_tracker.cpp
  battery_monitor.cpp
  preflight.cpp
  # finding the drones: which sweeps, and what their answers say (flockctl scan)
  channel_scan.cpp
  station_scan.cpp
  scan_table.cpp
  # the air each dongle is asked for (--check-config, status)
  air_budget.cpp
  recorder.cpp
  tick_stats.cpp
  # the loop that drives it, and the mission script
  station_loop.cpp
  mission_script.cpp
  report.cpp
  # the control socket (docs/control-protocol.md)
  control_server.cpp
  # the live view's scene and frames, its token, and the replayer's recordings
  live_view.cpp
  web_token.cpp
  recording_reader.cpp
  # systemd's notify protocol (READY, STATUS, WATCHDOG)
  service_notify.cpp)
target_link_libraries(flockd_daemon
  PUBLIC flockd_config flockd_formation flockd_crtp flockd_trajectory flockd_mocap flockd_web
         nlohmann_json::nlohmann_json
         Boost::headers
         spdlog::spdlog
  PRIVATE flockd_sim PkgConfig::LIBSYSTEMD)

add_executable(flockd main.cpp)
target_link_libraries(flockd PRIVATE flockd_daemon CLI11::CLI11)
target_compile_definitions(flockd PRIVATE FLOCKD_VERSION="${PROJECT_VERSION}")
# Pretty-prints a radio capture (docs/capture.md).
add_executable(flockd-sitl sitl_swarm_tool.cpp)
target_link_libraries(flockd-sitl PRIVATE flockd_daemon flockd_sim)
add_executable(flockd-capture capture_tool.cpp)
# Serves the live view's page over a flight recording (docs/live-view.md).
add_executable(flockd-view view_tool.cpp)
target_link_libraries(flockd-view PRIVATE flockd_daemon CLI11::CLI11)
target_compile_definitions(flockd-view PRIVATE FLOCKD_VERSION="${PROJECT_VERSION}")
target_link_libraries(flockd-capture PRIVATE flockd_crtp)
# The control socket's client.
add_executable(flockctl flockctl.cpp scan_table.cpp)
target_link_libraries(flockctl PRIVATE flockd_base nlohmann_json::nlohmann_json CLI11::CLI11)

include(GNUInstallDirs)
install(TARGETS flockd flockd-capture flockd-view flockctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
