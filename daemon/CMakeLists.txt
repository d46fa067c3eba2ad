# flockd: the station. For now the flight planner (--dry-run) and the config tools; the
# streaming loop, mission, control socket and flockctl build on this layer.
add_library(flockd_daemon STATIC flight_planner.cpp sim_flight.cpp)
target_link_libraries(flockd_daemon PUBLIC flockd_config flockd_formation flockd_crtp)

add_executable(flockd main.cpp)
target_link_libraries(flockd PRIVATE flockd_daemon CLI11::CLI11)
# Pretty-prints a radio capture (docs/capture.md).
add_executable(flockd-capture capture_tool.cpp)
target_link_libraries(flockd-capture PRIVATE flockd_crtp)

install(TARGETS flockd flockd-capture RUNTIME DESTINATION bin)
