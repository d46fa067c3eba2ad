# The simulator's tests: dynamics, the mock Crazyradio, the simulated Crazyflie on the air.
set(sim_test_sources
  test_dynamics.cpp
  test_position_filter.cpp
  test_mock_crazyradio.cpp
  test_simulated_crazyflie.cpp)

flockd_unit_test(test_sim SOURCES ${sim_test_sources} LIBS flockd_sim)
