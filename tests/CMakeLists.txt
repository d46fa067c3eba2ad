# Tests mirror the source tree: tests/<layer>/ for unit tests (doctest), tests/hil for the
# real binaries on the mock radio, tests/fuzz for libFuzzer harnesses, tests/bench for
# Google Benchmark executables (built, never timed by ctest).

add_library(flockd_test_main STATIC doctest_main.cpp)
target_link_libraries(flockd_test_main PUBLIC doctest::doctest)

# Counts heap allocations (replaces operator new) for "allocates nothing" checks.
add_library(flockd_alloc_counter STATIC support/alloc_counter.cpp)
target_include_directories(flockd_alloc_counter PUBLIC ${PROJECT_SOURCE_DIR})

# flockd_unit_test(<name> SOURCES <files...> LIBS <targets...> [NO_TEST])
# NO_TEST: the caller adds the ctest entries itself (e.g. one executable split in parts).
function(flockd_unit_test name)
  cmake_parse_arguments(ARG "NO_TEST" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE flockd_test_main ${ARG_LIBS})
  target_compile_definitions(${name} PRIVATE
    FLOCKD_SOURCE_DIR="${PROJECT_SOURCE_DIR}" FLOCKD_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(NOT ARG_NO_TEST)
    add_test(NAME ${name} COMMAND ${name})
  endif()
endfunction()

# The SITL tier (docs/testing.md): the real Crazyflie firmware's cf2, built by
# scripts/sitl-firmware. Empty: those tests skip, each with one line saying how to get it.
set(FLOCKD_SITL_CF2 "" CACHE FILEPATH "cf2 of the Crazyflie firmware's SITL build")

add_subdirectory(formation)
add_subdirectory(crtp)
add_subdirectory(trajectory)
add_subdirectory(mocap)
add_subdirectory(sim)
# The firmware's controllers (docs/controllers.md); not flown by the simulator yet.
add_subdirectory(sim/controller)
add_subdirectory(config)
add_subdirectory(web)
add_subdirectory(daemon)
add_subdirectory(hil)
add_subdirectory(systemd)
add_subdirectory(fuzz)
if(FLOCKD_BENCH)
  add_subdirectory(bench)
endif()
add_subdirectory(hil_results)
