#pragma once
// What an idle OpenMP thread does (docs/performance.md, "Scaling"): dem's default is to spin
// kDefaultSpinCount times (GOMP_SPINCOUNT), a fraction of a millisecond, then sleep.
// libgomp's own default (300000 spins, about 10 ms) holds a core long after the work has
// moved on, and on a machine whose cores are shared with other processes every barrier can
// then cost a time slice. Sleeping at once (OMP_WAIT_POLICY=passive, dem's default before
// 2026-12-24) costs a wake-up of every thread at every parallel loop: the paper's bed (a
// step of ~60 us) ran at 0.33 to 0.35 times one thread's speed on two threads passive, and at
// 1.42 to 1.45 times with 3000 spins, on a quiet machine; with two busy processes on the two
// cores, 0.33 passive against 0.92 with 3000 spins. A user's OMP_WAIT_POLICY or GOMP_SPINCOUNT
// is left as it is (OMP_WAIT_POLICY=active on a dedicated node).
//
// libgomp reads its environment when it is loaded, before main(): an executable that wants
// the setting calls use_default_omp_wait_policy(argv) first thing in main(), which, when
// neither OMP_WAIT_POLICY nor GOMP_SPINCOUNT is set, sets GOMP_SPINCOUNT and executes the
// program again (the same process: the pid stays).
#include <unistd.h>

#include <cstdlib>

namespace dem {

constexpr const char* kDefaultSpinCount = "3000";

inline void use_default_omp_wait_policy(char** argv) {
#if defined(_OPENMP) && defined(__linux__)
  if (std::getenv("OMP_WAIT_POLICY") != nullptr || std::getenv("GOMP_SPINCOUNT") != nullptr) return;
  if (::setenv("GOMP_SPINCOUNT", kDefaultSpinCount, 0) != 0) return;
  ::execv("/proc/self/exe", argv);  // returns only on failure: then libgomp's default
#else
  (void)argv;
#endif
}

}  // namespace dem
