# The configuration layer: YAML -> FlightConfig, --set overrides, print_config round trips,
# waypoint CSVs, and the shipped examples and docs kept in step with the code.
flockd_unit_test(test_config
  SOURCES
    test_config_errors.cpp
    test_config_overrides.cpp
    test_config_print.cpp
    test_config_files.cpp
    test_config_script.cpp
    test_config_bounds.cpp
    test_config_arena.cpp
    test_config_firmware_params.cpp
  LIBS flockd_config)
