#!/bin/bash
# Are this machine's cores equal? Times three loops pinned to each core alone, then on all
# cores at once (docs/performance.md, "Scaling"): a latency-bound chain of dependent
# multiply-adds, a streaming a + c b over 64 MB arrays, and dem's own fixed-step bench on the
# paper bed (one thread); and a cache line's round trip between two cores. Usage: tools/core_speeds.sh [path to dem]  (default build/tools/dem)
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
cat > "$work/pingpong.c" <<'C'
#define _GNU_SOURCE
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static _Atomic long flag = 0;
static int other_core;
enum { N = 200000 };
static void pin(int c) { cpu_set_t s; CPU_ZERO(&s); CPU_SET(c, &s); pthread_setaffinity_np(pthread_self(), sizeof s, &s); }
static void* other(void* arg) { (void)arg; pin(other_core); for (long i = 0; i < N; i++) { while (atomic_load(&flag) != 2 * i + 1) ; atomic_store(&flag, 2 * i + 2); } return 0; }
int main(int argc, char** argv) {
  if (argc < 3) return 2;
  other_core = atoi(argv[2]);
  pthread_t t; pthread_create(&t, 0, other, 0); pin(atoi(argv[1]));
  struct timespec a, b; clock_gettime(CLOCK_MONOTONIC, &a);
  for (long i = 0; i < N; i++) { atomic_store(&flag, 2 * i + 1); while (atomic_load(&flag) != 2 * i + 2) ; }
  clock_gettime(CLOCK_MONOTONIC, &b); pthread_join(t, 0);
  printf("%.0f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / N);
  return 0;
}
C
gcc -O2 "$work/chain.c" -o "$work/chain"
gcc -O2 "$work/stream.c" -o "$work/stream"
gcc -O2 -pthread "$work/pingpong.c" -o "$work/pingpong"
cores=$(taskset -pc $$ | sed 's/.*: //' | tr ',' ' ')
seconds() { /usr/bin/time -f %e -o "$work/t.$1" taskset -c "$1" "${@:2}" > /dev/null; }
for what in chain stream; do
  for c in $cores; do seconds "$c" "$work/$what"; echo "$what alone on core $c: $(cat "$work/t.$c") s"; done
  for c in $cores; do seconds "$c" "$work/$what" & done; wait
  for c in $cores; do echo "$what on core $c with the others busy: $(cat "$work/t.$c") s"; done
done
# A cache line passed back and forth between the first two cores (an atomic counter): what a
# barrier between two threads costs at least.
set -- $cores
if [ $# -ge 2 ]; then echo "round trip of a cache line between cores $1 and $2: $("$work/pingpong" "$1" "$2") ns"; fi
for c in $cores; do
  echo "dem bench, paper bed, one thread on core $c: $(taskset -c "$c" "$dem" bench --threads 1 --no-large --windows 5 | grep 'paper bed,' | awk '{print $7}') particle-steps/s"
done
