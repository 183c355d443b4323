#pragma once
// Loops over the process's threads (dem/parallel/threads.hpp) whose results do not depend on
// the thread count, bit for bit (docs/performance.md, "Threads"): every index is worked on
// by exactly one thread, and every floating-point sum is taken in an order fixed by the data
// alone (blocks of kSumBlock consecutive items, summed in block order), whatever the number
// of threads. A loop may therefore run on one thread or on many by its size alone.
//
// DEM_OMP(directive) is an OpenMP pragma when the compiler has OpenMP, nothing otherwise.
#include <algorithm>
#include <array>
#include <atomic>
#include <cstddef>
#include <memory>
#include <type_traits>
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

// The threads a loop over `items` items is given, the one rule of every threaded loop: one
// below the grain, parallel_min_items() (threads.hpp: smaller loops lose more to starting the
// team than they gain), or `min_items` when given (a loop whose items are blocks of work);
// above it thread_count(), but at most one thread per quarter grain, so that on a node of
// many cores a loop just above the grain is not cut into pieces too small to pay for their
// threads (at the default grain 512 particles a thread, about what a thread's start costs in
// binning). Up to 4 threads, a loop at or above the grain gets them all.
inline int threads_for(std::size_t items, std::size_t min_items = 0) {
  const std::size_t grain = min_items > 0 ? min_items : parallel_min_items();
  const int threads = thread_count();
  if (items < grain || threads <= 1) return 1;
  const std::size_t per_thread = std::max<std::size_t>(1, grain / 4);
  return static_cast<int>(std::min(static_cast<std::size_t>(threads), std::max<std::size_t>(1, items / per_thread)));
}
// Whether a loop over `items` items goes to the threads (threads_for).
inline bool worth_threads(std::size_t items, std::size_t min_items = 0) { return threads_for(items, min_items) > 1; }

// The number of pieces a loop over `n` items is cut into on `threads` threads:
// kPiecesPerThread per thread (fewer for a loop of fewer items). Which thread works on an
// item changes nothing in the results.
constexpr std::size_t kPiecesPerThread = 4;
inline std::size_t loop_pieces(std::size_t n, int threads) {
  return std::min(n, static_cast<std::size_t>(threads) * kPiecesPerThread);
}

// Pieces [0, pieces) dealt to a team of `threads` threads, each first taking, in order, the
// pieces of its own block (thread t: [t P / T, (t + 1) P / T)), then helping the others with
// what is left of theirs. A thread thus works on the same pieces step after step while the
// cores keep pace, so the particles it touches stay in its core's cache (on the paper's bed,
// which fits in a core's cache, 2 threads ran at 0.70x one thread's speed with the pieces
// taken in turn by whichever thread was free, 1.45x with fixed blocks: docs/performance.md,
// "Scaling"); and a thread whose core another process holds up delays the others by one
// piece at most, not by its whole block. Used inside a parallel region of `threads` threads,
// each calling run() once; run() does not wait for the others.
class PieceQueues {
 public:
  PieceQueues(std::size_t pieces, int threads)
      : pieces_(pieces), threads_(static_cast<std::size_t>(std::max(1, threads))) {
    if (threads_ > kInlineThreads) {  // else the counters are a member: no allocation per loop
      heap_ = std::make_unique<Counter[]>(threads_);
      next_ = heap_.get();
    }
    for (std::size_t t = 0; t < threads_; ++t) next_[t].value.store(begin(t), std::memory_order_relaxed);
  }
  PieceQueues(const PieceQueues&) = delete;
  PieceQueues& operator=(const PieceQueues&) = delete;
  // body(piece) for the pieces this thread takes: its own block first, then the others'.
  template <class Body>
  void run(int thread, Body&& body) {
    const auto own = static_cast<std::size_t>(thread);
    for (std::size_t s = 0; s < threads_; ++s) {
      const std::size_t t = (own + s) % threads_;
      const std::size_t end = begin(t + 1);
      for (std::size_t k = next_[t].value.fetch_add(1, std::memory_order_relaxed); k < end;
           k = next_[t].value.fetch_add(1, std::memory_order_relaxed))
        body(k);
    }
  }

 private:
  std::size_t begin(std::size_t t) const { return pieces_ * t / threads_; }
  struct alignas(64) Counter {  // a cache line of its own
    std::atomic<std::size_t> value{0};
  };
  static constexpr std::size_t kInlineThreads = 8;
  std::size_t pieces_, threads_;
  std::array<Counter, kInlineThreads> inline_{};
  std::unique_ptr<Counter[]> heap_;
  Counter* next_ = inline_.data();
};

// The items [first, last) of piece k when `n` items are cut into `pieces` pieces.
inline std::size_t piece_begin(std::size_t n, std::size_t k, std::size_t pieces) { return n * k / pieces; }

// The loop over [0, n) in contiguous pieces, written once: body(first, last, partial) for
// each piece [first, last), on the threads when worth it (loop_pieces pieces, PieceQueues),
// else once for [0, n). Each thread folds its pieces into a partial of its own, started from
// `identity`; the partials are then merged into the result by merge(result, partial), in an
// order that depends on the threads. So the result is the same on any number of threads only
// for a merge whose outcome does not depend on the order or the grouping (a maximum, a
// minimum, an or: exact in floating point too). A sum is not such a merge: blocked_sum is.
// An empty Partial (parallel_for) is not merged at all.
template <class Partial, class PieceBody, class Merge>
Partial parallel_reduce(std::size_t n, const Partial& identity, PieceBody&& body, Merge&& merge,
                        std::size_t min_items = 0) {
  Partial result = identity;
  const int threads = threads_for(n, min_items);
  if (threads <= 1) {
    body(std::size_t{0}, n, result);
    return result;
  }
  const std::size_t pieces = loop_pieces(n, threads);
  PieceQueues queues(pieces, threads);
  DEM_OMP(omp parallel num_threads(threads)) {
    Partial own = identity;
    queues.run(current_thread(), [&](std::size_t k) { body(piece_begin(n, k, pieces), piece_begin(n, k + 1, pieces), own); });
    if constexpr (!std::is_empty_v<Partial>) {
      DEM_OMP(omp critical(dem_parallel_reduce))
      merge(result, own);
    }
  }
  (void)merge;  // (an empty Partial, or no OpenMP)
  return result;
}

// body(i) for i in [0, n), in contiguous pieces over the threads when worth it.
template <class Body>
void parallel_for(std::size_t n, Body&& body, std::size_t min_items = 0) {
  if (!worth_threads(n, min_items)) {  // (the same as below; written out, it inlines better)
    for (std::size_t i = 0; i < n; ++i) body(i);
    return;
  }
  struct Nothing {};
  parallel_reduce(
      n, Nothing{},
      [&](std::size_t first, std::size_t last, Nothing&) {
        for (std::size_t i = first; i < last; ++i) body(i);
      },
      [](Nothing&, const Nothing&) {}, min_items);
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
