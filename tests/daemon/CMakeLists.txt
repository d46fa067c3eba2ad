flockd_unit_test(test_daemon
  SOURCES test_flight_planner.cpp test_flockd_cli.cpp test_sim_flight.cpp
        test_control_server.cpp test_service_notify.cpp test_reference_setpoint.cpp
        test_air_budget.cpp
  LIBS flockd_daemon)
add_dependencies(test_daemon flockd flockd-capture flockctl)
target_compile_definitions(test_daemon PRIVATE FLOCKD_EXE="$<TARGET_FILE:flockd>"
                                               FLOCKCTL_EXE="$<TARGET_FILE:flockctl>")

# flockd-capture on a capture written by the real scheduler's format.
add_test(NAME flockd_capture_tool
         COMMAND ${CMAKE_COMMAND} -DTOOL=$<TARGET_FILE:flockd-capture>
                 -DINPUT=${CMAKE_CURRENT_SOURCE_DIR}/data/capture-sample.jsonl
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_capture_tool.cmake)

# The mission state machine, the VC time scaling and the station on the mock radio.
flockd_unit_test(test_mission
  SOURCES test_mission.cpp test_vc_clock.cpp test_station.cpp test_safety_property.cpp
          test_settle_tracker.cpp
  LIBS flockd_daemon)
