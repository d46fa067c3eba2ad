flockd_unit_test(test_daemon
  SOURCES test_flight_planner.cpp test_flockd_cli.cpp test_sim_flight.cpp
  LIBS flockd_daemon)
add_dependencies(test_daemon flockd flockd-capture)
target_compile_definitions(test_daemon PRIVATE FLOCKD_EXE="$<TARGET_FILE:flockd>")

# flockd-capture on a capture written by the real scheduler's format.
add_test(NAME flockd_capture_tool
         COMMAND ${CMAKE_COMMAND} -DTOOL=$<TARGET_FILE:flockd-capture>
                 -DINPUT=${CMAKE_CURRENT_SOURCE_DIR}/data/capture-sample.jsonl
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_capture_tool.cmake)
