#pragma once
// Eigen's dense module, for the code that uses Eigen (docs/performance.md, "Eigen"). Include
// it through this header, and before any other header that could pull in <immintrin.h>:
// GCC 12 warns -Wmaybe-uninitialized inside its own avx512fintrin.h when Eigen's AVX-512
// reductions are inlined (-march=native on an AVX-512 machine; GCC bug 105593, a false
// positive: the intrinsic's "undefined" operand is meant to be undefined). The warning's
// location is in that header, so silencing it around the first inclusion silences exactly
// it, and nothing in dem's own code.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <Eigen/Dense>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
