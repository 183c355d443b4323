#pragma once
// What an idle OpenMP thread does (docs/performance.md, "Threads"): dem's default is
// OMP_WAIT_POLICY=passive, to sleep at once. libgomp's default (OMP_WAIT_POLICY unset) spins
// 300000 times, about 10 ms, before it sleeps: on a machine whose cores are shared with other
// processes (a 2-core machine running two tests, other users' jobs) a spinning thread holds
// its core while the thread it waits for is not running, and every barrier of a step can cost
// a time slice: a 0.4 s run of the paper's scene took 11 to 45 s on 2 threads under a load of
// 12 to 17. Under a load of 10 to 12, the paper's scene on 2 threads ran at 1.3 to 1.8 times
// one thread's speed passive, 0.4 to 0.6 times with 1000 spins, 0.1 with OMP_WAIT_POLICY=active
// (docs/performance.md, "Scaling"). On a dedicated node, OMP_WAIT_POLICY=active is the faster.
//
// libgomp reads its environment when it is loaded, before main(): an executable that wants
// the setting calls use_default_omp_wait_policy(argv) first thing in main(), which, when
// neither OMP_WAIT_POLICY nor GOMP_SPINCOUNT is set, sets OMP_WAIT_POLICY and executes the
// program again (the same process: the pid stays); a user's setting is left as it is.
#include <unistd.h>

#include <cstdlib>

namespace dem {

inline void use_default_omp_wait_policy(char** argv) {
#if defined(_OPENMP) && defined(__linux__)
  if (std::getenv("OMP_WAIT_POLICY") != nullptr || std::getenv("GOMP_SPINCOUNT") != nullptr) return;
  if (::setenv("OMP_WAIT_POLICY", "passive", 0) != 0) return;
  ::execv("/proc/self/exe", argv);  // returns only on failure: then libgomp's default
#else
  (void)argv;
#endif
}

}  // namespace dem
