#!/usr/bin/env python3
"""The threads of each run of `dem study breakage` in one process (docs/breakage.md,
"Threads"): OMP_NUM_THREADS when it is set, else the cores shared out over the runs at once
(--jobs), max(1, cores // jobs), so that runs at once do not oversubscribe the cores.

    check_study_threads.py DEM_EXE SOURCE_DIR WORK_DIR

Runs a one-run study (the 6 x 6 x 6 bed, 0.002 periods) three ways and compares the count the
study prints with the one computed here. Exit status 0 if all agree.
"""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

EXE, SRC, WORK = Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve(), Path(sys.argv[3]).resolve()
CORES = len(os.sched_getaffinity(0))  # what dem's available_cores() (omp_get_num_procs) counts


def threads_per_run(jobs, omp_num_threads):
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    if omp_num_threads is not None:
        env["OMP_NUM_THREADS"] = str(omp_num_threads)
    out = WORK / f"study_j{jobs}_t{omp_num_threads}"
    shutil.rmtree(out, ignore_errors=True)
    small = ["--set", "particles.lattice.counts=[6,6,6]", "--set", "domain.x_length=6e-4", "--set",
             "domain.y_length=6e-4", "--set", "particles.agglomerate.centre_index=[3,3,3]"]
    r = subprocess.run([str(EXE), "study", "breakage", "--scene", str(SRC / "data/scenes/paper.toml"), "--protocol",
                        "lattice", "--phi", "10", "--periods", "0.002", "--sample", "0.001", "--fit-from", "0",
                        "--compare-integrator", "", "--bootstrap", "50", *small, "--jobs", str(jobs), "--report", "",
                        "--out-dir", str(out)], capture_output=True, text=True, env=env, timeout=300)
    if r.returncode != 0:
        sys.exit(f"FAIL: the study (--jobs {jobs}, OMP_NUM_THREADS={omp_num_threads}) exited {r.returncode}: "
                 f"{r.stderr.strip()[-300:]}")
    m = re.search(r"(\d+) at once, (\d+) threads? per run", r.stdout)
    if not m:
        sys.exit(f"FAIL: no 'N at once, T threads per run' line in:\n{r.stdout}")
    return int(m.group(1)), int(m.group(2))


def main():
    WORK.mkdir(parents=True, exist_ok=True)
    failed = 0
    for jobs, omp, expected in [(1, None, CORES), (2, None, max(1, CORES // 2)), (2, 3, 3)]:
        at_once, threads = threads_per_run(jobs, omp)
        ok = at_once == jobs and threads == expected
        failed += not ok
        print(f"{'PASS' if ok else 'FAIL'}: --jobs {jobs}, OMP_NUM_THREADS {omp if omp else 'unset'}, {CORES} cores: "
              f"{at_once} at once, {threads} threads per run (expected {jobs} and {expected})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
