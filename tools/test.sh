#!/usr/bin/env bash
# The test suite on a fresh machine: install what is missing, build and run every test
# through ctest, twice: a Release build (build/) and a Debug build with AddressSanitizer and
# UndefinedBehaviorSanitizer (build-sanitize/). Warnings are errors in both. Then a short
# run of the scene-loader fuzzer (tools/fuzz.sh, clang + libFuzzer, build-fuzz/).
set -euo pipefail
cd "$(dirname "$0")/.."
source tools/setup.sh
dem_install_dependencies
# Release (warnings as errors), then Debug with AddressSanitizer and UndefinedBehaviorSanitizer.
# --release, --sanitize or --fuzz runs only one of them. DEM_CI_FUZZ_SECONDS sets the fuzz
# run's length (default 60 s; tools/fuzz.sh alone runs 600 s).
mode=${1:-all}
case "$mode" in all|--release|--sanitize|--fuzz) ;; *) echo "usage: tools/test.sh [--release|--sanitize|--fuzz]" >&2; exit 2 ;; esac
# ctest runs as many tests at once as there are cores, so each test's dem uses one thread
# unless the test asks for more (the tests of threads do): OMP_NUM_THREADS=1 for ctest only
# (dem's default thread count honours it, lib/dem/parallel/threads.hpp; so does nproc, which
# is why it is not exported: the builds and the count of tests at once must see every core).
if [ "$mode" = all ] || [ "$mode" = --release ]; then
  dem_build build Release -DDEM_WERROR=ON
  OMP_NUM_THREADS=1 ctest --test-dir build --output-on-failure --parallel "$(nproc)"
fi
if [ "$mode" = all ] || [ "$mode" = --sanitize ]; then
  dem_build build-sanitize Debug -DDEM_SANITIZE=ON -DDEM_WERROR=ON
  OMP_NUM_THREADS=1 ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-sanitize --output-on-failure --parallel "$(nproc)"
fi
if [ "$mode" = all ] || [ "$mode" = --fuzz ]; then
  bash tools/fuzz.sh "${DEM_CI_FUZZ_SECONDS:-60}"
fi
