#include "dem/parallel/threads.hpp"

#include "dem/parallel/parallel_for.hpp"  // kMaxThreadCount

#include <algorithm>
#include <atomic>
#include <cstdlib>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace dem {

int available_cores() {
#ifdef _OPENMP
  return std::max(1, omp_get_num_procs());
#else
  return 1;
#endif
}

int requested_thread_count() {
  if (const char* value = std::getenv("OMP_NUM_THREADS")) {
    char* end = nullptr;
    const long n = std::strtol(value, &end, 10);
    if (end != value && n >= 1 && n <= kMaxThreadCount && (*end == '\0' || *end == ',')) return static_cast<int>(n);
  }
  return 0;
}

int default_thread_count() {
  const int requested = requested_thread_count();
  return requested > 0 ? requested : available_cores();
}

void set_thread_count(int count) {
#ifdef _OPENMP
  omp_set_num_threads(std::max(1, count));
#else
  (void)count;
#endif
}

namespace {
std::atomic<std::size_t> parallel_min_items_{kDefaultParallelMinItems};
}

std::size_t parallel_min_items() { return parallel_min_items_.load(std::memory_order_relaxed); }
void set_parallel_min_items(std::size_t items) { parallel_min_items_.store(std::max<std::size_t>(1, items)); }

int thread_count() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

int current_thread() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

}  // namespace dem
