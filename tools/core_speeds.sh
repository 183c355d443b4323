#!/bin/bash
# Are this machine's cores equal? Times three loops pinned to each core alone, then on all
# cores at once (docs/performance.md, "Scaling"): a latency-bound chain of dependent
# multiply-adds, a streaming a + c b over 64 MB arrays, and dem's own fixed-step bench on the
# paper bed (one thread). Usage: tools/core_speeds.sh [path to dem]  (default build/tools/dem)
set -euo pipefail
dem=${1:-build/tools/dem}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cat > "$work/chain.c" <<'C'
#include <stdio.h>
int main(void) { volatile double x = 1; for (long i = 0; i < 400000000; i++) x = x * 1.0000001 + 1e-9; printf("%f\n", x); return 0; }
C
cat > "$work/stream.c" <<'C'
#include <stdio.h>
#include <stdlib.h>
int main(void) {
  long n = 1L << 23; double *a = malloc(n * 8), *b = malloc(n * 8), *c = malloc(n * 8);
  for (long i = 0; i < n; i++) { a[i] = 1; b[i] = 2; c[i] = 0; }
  for (int r = 0; r < 60; r++) for (long i = 0; i < n; i++) c[i] = a[i] + 1.0001 * b[i];
  printf("%f\n", c[7]); return 0;
}
C
gcc -O2 "$work/chain.c" -o "$work/chain"
gcc -O2 "$work/stream.c" -o "$work/stream"
cores=$(taskset -pc $$ | sed 's/.*: //' | tr ',' ' ')
seconds() { /usr/bin/time -f %e -o "$work/t.$1" taskset -c "$1" "${@:2}" > /dev/null; }
for what in chain stream; do
  for c in $cores; do seconds "$c" "$work/$what"; echo "$what alone on core $c: $(cat "$work/t.$c") s"; done
  for c in $cores; do seconds "$c" "$work/$what" & done; wait
  for c in $cores; do echo "$what on core $c with the others busy: $(cat "$work/t.$c") s"; done
done
for c in $cores; do
  echo "dem bench, paper bed, one thread on core $c: $(taskset -c "$c" "$dem" bench --threads 1 --no-large --windows 5 | grep 'paper bed,' | awk '{print $7}') particle-steps/s"
done
