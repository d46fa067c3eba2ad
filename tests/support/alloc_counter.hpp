#pragma once
// Counts every heap allocation of the process (operator new is replaced in
// alloc_counter.cpp), so a benchmark can report allocations per iteration.

namespace flockd::testing {
long heap_allocations();
}  // namespace flockd::testing
