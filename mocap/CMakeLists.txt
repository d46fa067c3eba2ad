# Motion capture: pose sources (the plain UDP input, OptiTrack NatNet, Qualisys RT), the
# table of the latest pose per tracked body and its tracking health. Pure of radio and
# formation (docs/architecture.md): the daemon puts the poses on the air.
find_package(Boost 1.74 REQUIRED)

# The codec, the table and the listen address parser: no I/O (what the fuzz harness and the
# config link).
add_library(flockd_mocap_codec STATIC plain_codec.cpp natnet_codec.cpp qtm_codec.cpp
            pose_table.cpp up_axis.cpp)
target_link_libraries(flockd_mocap_codec PUBLIC flockd_base Eigen3::Eigen
                      PRIVATE nlohmann_json::nlohmann_json)

add_library(flockd_mocap STATIC plain_udp_source.cpp natnet_source.cpp qtm_source.cpp)
target_link_libraries(flockd_mocap PUBLIC flockd_mocap_codec Boost::headers)
