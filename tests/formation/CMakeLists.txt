flockd_unit_test(test_formation
  SOURCES
    test_se3.cpp
    test_formation_shape.cpp
    test_vc_trajectory.cpp
    test_references.cpp
    test_body_rates.cpp
    test_assignment.cpp
    test_transition.cpp
    test_reynolds_metrics.cpp
    test_flight_plan.cpp
    test_arena.cpp
    test_no_allocation.cpp
  LIBS flockd_formation flockd_alloc_counter)
