# YAML -> validated FlightConfig, and back (print_config). Uses the real parsers of the layers
# below (crtp::parse_uri, FormationShape, VcTrajectory, mocap::parse_listen) so validation
# matches flight.
add_library(flockd_config STATIC
  flight_config.cpp
  yaml_reader.cpp
  overrides.cpp
  waypoints_csv.cpp
  config_loader.cpp
  config_printer.cpp)
target_link_libraries(flockd_config PUBLIC flockd_formation flockd_crtp flockd_mocap_codec yaml-cpp)
