# The paper's scenarios held to their bands (README.md here): every
# config/examples/paper-*.yaml, each variant its paper-*.bands.json names, flown with
# --runs 2 --seed 1 on the mock radio and the simulated clock; fails when a metric leaves
# its band. Python 3, standard library only; labelled `hil` and `results`.
find_package(Python3 COMPONENTS Interpreter)
if(NOT Python3_Interpreter_FOUND)
  message(WARNING "python3 not found: the paper-results test (tests/hil_results) is not added")
  return()
endif()

# All twenty paper variants take ~6 s in Release, swarm-50 (50 drones) 12 s more, where the
# bands are held. Under ASan+UBSan (~55 s for the paper's, the last test to finish) the
# point is memory safety of the same code, so it flies the two scenarios that reach most of
# it: paper-dynamic (a fault, detection, reshape around a keep-out) and paper-12 (two
# radios, layers, ordered landing).
# FLOCKD_RESULTS_ONLY in the environment (comma-separated scenario names) runs fewer.
if(FLOCKD_SANITIZE)
  set(_results_timeout 180)
  set(_results_only FLOCKD_RESULTS_ONLY=paper-dynamic,paper-12)
else()
  set(_results_timeout 60)
  set(_results_only "")
endif()

add_test(NAME hil_paper_results
         COMMAND ${CMAKE_COMMAND} -E env
                 FLOCKD_EXE=$<TARGET_FILE:flockd> ${_results_only}
                 PYTHONDONTWRITEBYTECODE=1
                 ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_paper_bands.py
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# COST: started first, so the parallel run does not end waiting for it.
set_tests_properties(hil_paper_results PROPERTIES LABELS "hil;results" TIMEOUT ${_results_timeout}
                     COST 100)
