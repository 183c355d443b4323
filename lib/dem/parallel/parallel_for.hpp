#pragma once
// Loops over the process's threads (dem/parallel/threads.hpp) whose results do not depend on
// the thread count, bit for bit (docs/performance.md, "Threads"): every index is worked on
// by exactly one thread, and every floating-point sum is taken in an order fixed by the data
// alone (blocks of kSumBlock consecutive items, summed in block order), whatever the number
// of threads. A loop may therefore run on one thread or on many by its size alone.
//
// DEM_OMP(directive) is an OpenMP pragma when the compiler has OpenMP, nothing otherwise.
#include <algorithm>
#include <cstddef>
#include <vector>

#include "dem/parallel/threads.hpp"

#ifdef _OPENMP
#define DEM_OMP(directive) _Pragma(#directive)
#else
#define DEM_OMP(directive)
#endif

namespace dem {

// The most threads a process may be given (run.threads, --threads).
constexpr int kMaxThreadCount = 1024;

// Whether a loop over `items` items goes to the threads: at least parallel_min_items() of them
// (threads.hpp: smaller loops lose more to starting the team than they gain), or `min_items`
// when given (a loop whose items are blocks of work).
inline bool worth_threads(std::size_t items, std::size_t min_items = 0) {
  return items >= (min_items > 0 ? min_items : parallel_min_items()) && thread_count() > 1;
}

// The pieces a loop over `n` items is cut into on `threads` threads: kPiecesPerThread per
// thread, which the threads take in turn as they finish one (schedule(dynamic, piece)), so
// that a thread whose core another process has taken holds the others up by one piece at
// most, not by its whole share. Which thread works on an item changes nothing in the results.
constexpr std::size_t kPiecesPerThread = 4;
inline std::size_t loop_piece(std::size_t n, int threads) {
  return std::max<std::size_t>(1, n / (static_cast<std::size_t>(threads) * kPiecesPerThread));
}

// body(i) for i in [0, n), in contiguous pieces over the threads when worth it.
template <class Body>
void parallel_for(std::size_t n, Body&& body, std::size_t min_items = 0) {
  if (worth_threads(n, min_items)) {
    [[maybe_unused]] const int threads = thread_count();  // unused without OpenMP
    [[maybe_unused]] const std::size_t piece = loop_piece(n, threads);
    DEM_OMP(omp parallel for schedule(dynamic, piece) num_threads(threads))
    for (std::size_t i = 0; i < n; ++i) body(i);
  } else {
    for (std::size_t i = 0; i < n; ++i) body(i);
  }
}

// The block of a blocked sum: fixed, so that the order of the additions is too.
constexpr std::size_t kSumBlock = 1024;
// The fewest blocks of kSumBlock items that go to the threads: the grain, in blocks.
inline std::size_t parallel_min_blocks() { return std::max<std::size_t>(2, parallel_min_items() / kSumBlock); }

// sum over i in [0, n) of term(i): each block of kSumBlock consecutive indices summed in
// index order from T{}, then the block sums in block order. The blocks are summed on the
// threads when there are several; the bits are those of one thread.
template <class T, class Term>
T blocked_sum(std::size_t n, Term&& term) {
  auto block = [&](std::size_t b) {
    T s{};
    const std::size_t end = std::min(n, (b + 1) * kSumBlock);
    for (std::size_t i = b * kSumBlock; i < end; ++i) s += term(i);
    return s;
  };
  const std::size_t blocks = (n + kSumBlock - 1) / kSumBlock;
  if (blocks <= 1) return blocks == 1 ? block(0) : T{};
  std::vector<T> sums(blocks);
  parallel_for(blocks, [&](std::size_t b) { sums[b] = block(b); }, parallel_min_blocks());
  T total = sums[0];
  for (std::size_t b = 1; b < blocks; ++b) total += sums[b];
  return total;
}

}  // namespace dem
