# Onboard trajectories: the formats the high-level commander plays from its trajectory
# memory (poly4d, compressed), byte for byte. Pure: no radio, no clock.
add_library(flockd_trajectory STATIC poly4d_format.cpp compressed_format.cpp trajectory_compiler.cpp)
target_link_libraries(flockd_trajectory PUBLIC flockd_base flockd_crtp Eigen3::Eigen PRIVATE flockd_formation fmt::fmt)
