# Google Benchmark executables, one per layer: bench_<layer>. Built with the tree, run by
# hand or by scripts/bench; never timed by ctest (docs/performance.md has the numbers).
add_executable(bench_formation bench_formation.cpp)
target_link_libraries(bench_formation PRIVATE flockd_formation flockd_alloc_counter benchmark::benchmark)
add_executable(bench_crtp bench_crtp.cpp)
target_link_libraries(bench_crtp PRIVATE flockd_crtp benchmark::benchmark)
