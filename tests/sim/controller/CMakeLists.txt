flockd_unit_test(test_sim_controller
  SOURCES
    test_pid_axis.cpp
    test_controller_pid.cpp
    test_controller_mellinger.cpp
    test_power_distribution.cpp
    test_controller_select.cpp
  LIBS flockd_sim_controller)
target_include_directories(test_sim_controller PRIVATE ${PROJECT_SOURCE_DIR})
