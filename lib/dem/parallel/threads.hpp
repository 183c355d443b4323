#pragma once
// Threads of this process (OpenMP). Every parallel loop in dem gives results that do not
// depend on the thread count, bit for bit (docs/performance.md, "Threads"), so the count is a
// property of the process, not of a run: it is not written into output files.
#include <cstddef>

namespace dem {

// Cores this process may use (1 without OpenMP).
int available_cores();
// Threads the parallel loops use from now on (at least 1; without OpenMP a no-op).
void set_thread_count(int count);
int thread_count();

// The grain of the parallel loops: a loop over fewer items (particles, or pairs of a list) runs
// on the calling thread. Waking a team of threads and joining it costs 3 to 13 us on this 2-core
// VM (docs/performance.md, "Threads"), so a loop must hold tens of microseconds of work to gain:
// the paper's bed (4096 particles, 12032 pairs, ~75 us per step on one thread) ran at 0.55x on
// two threads against one at a grain of 4096 on a quiet machine, so it stays under the grain;
// the 64^3 bed (262144 particles) is far above it. Both paths give the same bits, so the grain
// changes speed only; tests lower it to run the threaded paths on small scenes. Process-wide,
// like the thread count.
constexpr std::size_t kDefaultParallelMinItems = 32768;
std::size_t parallel_min_items();
void set_parallel_min_items(std::size_t items);

}  // namespace dem
