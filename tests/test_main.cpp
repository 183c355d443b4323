#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include "dem/parallel/omp_wait_policy.hpp"

int main(int argc, char** argv) {
  // The tests run at all cores by default, as dem does (docs/performance.md, "Threads").
  dem::use_default_omp_wait_policy(argv);
  return doctest::Context(argc, argv).run();
}
