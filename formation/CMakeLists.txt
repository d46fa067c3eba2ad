# Pure math: SE(3), VC trajectory, formation shapes, slot assignment, transitions,
# Reynolds metrics, the flight plan. No I/O, no threads, no clock of its own.
add_library(flockd_formation STATIC
  formation_shape.cpp
  path_curve.cpp
  motion_profile.cpp
  vc_trajectory.cpp
  references.cpp
  body_rates.cpp
  assignment.cpp
  transition.cpp
  reynolds_metrics.cpp
  flight_plan.cpp
  arena.cpp)
target_link_libraries(flockd_formation PUBLIC flockd_base Eigen3::Eigen)
