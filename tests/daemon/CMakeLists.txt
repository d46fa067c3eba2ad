flockd_unit_test(test_daemon
  SOURCES test_flight_planner.cpp test_flockd_cli.cpp test_sim_flight.cpp
        test_control_server.cpp test_service_notify.cpp test_reference_setpoint.cpp
        test_air_budget.cpp test_marker_tracker.cpp test_battery_monitor.cpp test_preflight.cpp
        test_channel_scan.cpp test_recorder.cpp test_recording_reader.cpp test_web_token.cpp
  LIBS flockd_daemon)
add_dependencies(test_daemon flockd flockd-capture flockctl)
set_tests_properties(test_daemon PROPERTIES COST 500)  # long under ASan: started early
target_compile_definitions(test_daemon PRIVATE FLOCKD_EXE="$<TARGET_FILE:flockd>"
                                               FLOCKCTL_EXE="$<TARGET_FILE:flockctl>")

# flockd-capture on a capture written by the real scheduler's format.
add_test(NAME flockd_capture_tool
         COMMAND ${CMAKE_COMMAND} -DTOOL=$<TARGET_FILE:flockd-capture>
                 -DINPUT=${CMAKE_CURRENT_SOURCE_DIR}/data/capture-sample.jsonl
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_capture_tool.cmake)

# The mission state machine, the VC time scaling and the station on the mock radio. One
# executable, three ctest entries of about equal length (the safety properties fly many
# swarms; under ASan the whole took 7.5 min on one core while the other sat idle), each
# case in exactly one of them.
flockd_unit_test(test_mission
  SOURCES test_mission.cpp test_vc_clock.cpp test_station.cpp test_safety_property.cpp
          test_onboard.cpp
          test_settle_tracker.cpp
  LIBS flockd_daemon NO_TEST)
set(_random_draws "random formations*")
add_test(NAME test_mission_random_draws COMMAND test_mission "--test-case=${_random_draws}")
add_test(NAME test_mission_safety
         COMMAND test_mission "--source-file=*test_safety_property.cpp"
                 "--test-case-exclude=${_random_draws}")
add_test(NAME test_mission_station
         COMMAND test_mission "--source-file-exclude=*test_safety_property.cpp")
# Longest first: on a fresh tree ctest has no timings, and these go by COST.
set_tests_properties(test_mission_random_draws test_mission_safety test_mission_station
                     PROPERTIES COST 1000)
