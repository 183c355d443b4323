#pragma once
// Threads of this process (OpenMP). Every parallel loop in dem gives results that do not
// depend on the thread count, bit for bit (docs/performance.md, "Threads"), so the count is a
// property of the process, not of a run: it is not written into output files.
#include <cstddef>

namespace dem {

// Cores this process may use (1 without OpenMP).
int available_cores();
// The thread count of a run that does not choose one: OMP_NUM_THREADS when it is set to a
// positive number (its first, for a list), else available_cores(). tools/test.sh sets it to 1,
// since ctest runs as many tests at once as there are cores; tests of threads ask for theirs.
int default_thread_count();
// OMP_NUM_THREADS when it is set to a positive number (its first, for a list), else 0.
int requested_thread_count();
// Threads the parallel loops use from now on (at least 1; without OpenMP a no-op).
void set_thread_count(int count);
int thread_count();
// The calling thread's number in its team (0 outside a parallel region, or without OpenMP).
int current_thread();

// The grain of the parallel loops: a loop over fewer items (particles, or pairs of a list) runs
// on the calling thread. Starting a team of threads and joining it costs microseconds, so a
// loop must hold several microseconds of work to gain. With each thread keeping its own
// particles (PieceQueues) and idle threads spinning a little (omp_wait_policy.hpp), the
// paper's bed (4096 particles, 12032 pairs, ~60 us per step on one thread) ran at 1.33 to
// 1.44x one thread's speed on two at grains of 1024 to 4096, 1.5 to 1.6x after later changes
// (docs/performance.md, "Scaling, fourth round"), so the grain sits below it. Both paths give
// the same bits, so the grain changes speed only; tests lower it to run the threaded paths on
// small scenes. Process-wide, like the thread count.
constexpr std::size_t kDefaultParallelMinItems = 2048;
std::size_t parallel_min_items();
void set_parallel_min_items(std::size_t items);

}  // namespace dem
