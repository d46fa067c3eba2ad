# Google Benchmark executables, one per layer: bench_<layer>. Built with the tree, run by
# hand or by scripts/bench; never timed by ctest (docs/performance.md has the numbers).
add_executable(bench_formation bench_formation.cpp)
target_link_libraries(bench_formation PRIVATE flockd_formation flockd_alloc_counter benchmark::benchmark)
add_executable(bench_crtp bench_crtp.cpp)
target_link_libraries(bench_crtp PRIVATE flockd_crtp flockd_sim benchmark::benchmark)
add_executable(bench_sim bench_sim.cpp)
target_link_libraries(bench_sim PRIVATE flockd_sim benchmark::benchmark)
add_executable(bench_trajectory bench_trajectory.cpp)
target_link_libraries(bench_trajectory PRIVATE flockd_trajectory benchmark::benchmark)
add_executable(bench_mocap bench_mocap.cpp)
target_link_libraries(bench_mocap PRIVATE flockd_mocap_codec flockd_daemon benchmark::benchmark)
# The daemon in real time: spawns the flockd built here (and flies the same in-process).
add_executable(bench_daemon bench_daemon.cpp)
target_link_libraries(bench_daemon PRIVATE flockd_daemon flockd_sim benchmark::benchmark)
target_compile_definitions(bench_daemon PRIVATE FLOCKD_BINARY="$<TARGET_FILE:flockd>"
                                                FLOCKD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(bench_daemon flockd)

# scripts/bench builds and runs exactly the benchmarks listed here: every bench_* executable
# of this directory, one "name<TAB>path" line each, written when the build is generated.
# Keep this last, after every add_executable.
get_directory_property(bench_targets BUILDSYSTEM_TARGETS)
set(bench_manifest "")
foreach(target IN LISTS bench_targets)
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "EXECUTABLE" AND target MATCHES "^bench_")
    string(APPEND bench_manifest "${target}\t$<TARGET_FILE:${target}>\n")
  endif()
endforeach()
file(GENERATE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/benchmarks.txt" CONTENT "${bench_manifest}")
