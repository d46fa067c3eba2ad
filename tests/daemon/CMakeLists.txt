flockd_unit_test(test_daemon
  SOURCES test_flight_planner.cpp test_flockd_cli.cpp
  LIBS flockd_daemon)
add_dependencies(test_daemon flockd)
target_compile_definitions(test_daemon PRIVATE FLOCKD_EXE="$<TARGET_FILE:flockd>")
