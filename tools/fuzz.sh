#!/usr/bin/env bash
# Fuzz the scene loader (fuzz/fuzz_scene.cpp, docs/reliability.md) for SECONDS (default
# 600): install clang if it is missing, configure a clang build with DEM_FUZZ=ON in
# build-fuzz/, and run the fuzz_scene_short test for that long. New inputs collect in
# build-fuzz/fuzz/corpus/ (kept between runs); a crash, hang, leak or sanitizer report
# ends the run with its input in build-fuzz/fuzz/crash-*, leak-*, timeout-* or oom-*.
#   tools/fuzz.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
source tools/setup.sh
seconds=${1:-600}
case "$seconds" in '' | *[!0-9]*) echo "usage: tools/fuzz.sh [SECONDS]" >&2; exit 2 ;; esac
DEM_PACKAGES+=("${DEM_FUZZ_PACKAGES[@]}")
dem_install_dependencies
# -O1 -g without NDEBUG: fast enough to fuzz, with toml11's and our assertions on.
cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DDEM_FUZZ=ON -DDEM_FUZZ_SECONDS="$seconds" -DDEM_WERROR=ON >/dev/null
cmake --build build-fuzz --parallel "$(nproc)" --target fuzz_scene
ctest --test-dir build-fuzz -R '^fuzz_scene_short$' --output-on-failure --verbose
