# The Crazyflie firmware's controllers as the firmware computes them (docs/controllers.md):
# PID cascade, Mellinger, power distribution, selection by stabilizer.controller. Pure
# math on plain values: no I/O, no threads, no clock; Eigen only.
add_library(flockd_sim_controller STATIC
  firmware_types.cpp
  pid_axis.cpp
  controller_pid.cpp
  controller_mellinger.cpp
  power_distribution.cpp
  controller_select.cpp)
target_include_directories(flockd_sim_controller PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(flockd_sim_controller PUBLIC Eigen3::Eigen)
