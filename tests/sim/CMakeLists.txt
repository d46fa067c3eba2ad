# The simulator's tests: dynamics, the mock Crazyradio, the simulated Crazyflie on the air.
set(sim_test_sources
  test_dynamics.cpp
  test_kalman_core.cpp
  test_mock_crazyradio.cpp
  test_simulated_crazyflie.cpp
  test_high_level_eval.cpp
  test_onboard_trajectory.cpp
  test_high_level_trajectories.cpp)

flockd_unit_test(test_sim SOURCES ${sim_test_sources} LIBS flockd_sim flockd_trajectory)
# Among the longest under ASan: started first (ctest orders a fresh tree by COST).
set_tests_properties(test_sim PROPERTIES COST 500)

# The real firmware behind the physics (real time): tests/sim/test_sitl_firmware.cpp.
flockd_unit_test(test_sitl_firmware SOURCES test_sitl_firmware.cpp LIBS flockd_sim flockd_trajectory)
# Alone on the machine: the firmware's FreeRTOS clock lags the wall clock the physics runs
# on when other tests starve it (under ASan with -j2 a yaw ramp ended 17 degrees off). The
# real firmware's flights run once, in the unsanitized build; under the sanitizers the
# bridge runs against the fake cf2 (its watchdog and datagram cases).
if(FLOCKD_SANITIZE)
  set(_sitl_env "FLOCKD_SITL_CF2="
      "FLOCKD_SITL_SKIP=sanitized build: the real firmware's flights run in the g++ build")
else()
  set(_sitl_env "FLOCKD_SITL_CF2=${FLOCKD_SITL_CF2}")
endif()
set_tests_properties(test_sitl_firmware PROPERTIES LABELS sitl PROCESSORS 2
                     ENVIRONMENT "${_sitl_env}")
