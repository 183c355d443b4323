#!/usr/bin/env bash
# The test suite on a fresh machine: install what is missing, build (Release, warnings as
# errors) and run every test through ctest. With --sanitize: a Debug build with
# AddressSanitizer and UndefinedBehaviorSanitizer in build-sanitize/ instead.
set -euo pipefail
cd "$(dirname "$0")/.."
source tools/setup.sh
dem_install_dependencies
if [ "${1:-}" = "--sanitize" ]; then
  dir=build-sanitize
  dem_build "$dir" Debug -DDEM_SANITIZE=ON -DDEM_WERROR=ON
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
else
  dir=build
  dem_build "$dir" Release -DDEM_WERROR=ON
fi
ctest --test-dir "$dir" --output-on-failure --parallel "$(nproc)"
