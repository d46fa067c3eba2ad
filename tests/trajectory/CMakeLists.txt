flockd_unit_test(test_trajectory
  SOURCES test_poly4d_format.cpp test_compressed_format.cpp test_trajectory_compiler.cpp
  LIBS flockd_trajectory flockd_sim)
