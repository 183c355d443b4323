#!/usr/bin/env python3
"""`dem run` writes its samples on their time grid and ends at the end time, bit for bit.

usage: check_time_grid.py SOURCE_DIR   (the `dem` program from the DEM_EXE environment variable)

Runs data/scenes/paper.toml through `dem run` and reads /series/t with h5py:
  - `--set run.periods=0.05` (the command of docs/output.md; the fixed step at its default
    dt = t_c/50, no whole number of steps per interval): t[k] == k * interval for every
    sample and t[-1] == the end time;
  - `--set run.periods=0.0123 --set integrator.dt=3.17e-8` for each integrator kind: 1.23
    intervals of 1e-4 s, each 3154.57 steps: samples at 0, 1e-4 and the end only.
The comparisons are ==, not approximate. The grid time is k * interval as a double product
(what the run loop computes; not a sum of intervals) and the end time is computed as the
scene loader computes it: run.periods / vibration.frequency, both doubles as parsed from
the TOML text (Python's float division is the same IEEE division). The interval and the
frequency are read from the scene file itself.
"""
import os
import subprocess
import sys
import tempfile
import tomllib

import h5py


def run(dem, scene, out, overrides):
    args = [dem, "run", scene, "--quiet", "--out", out]
    for o in overrides:
        args += ["--set", o]
    done = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{' '.join(args)}: exit {done.returncode}\n{done.stdout}{done.stderr}"
    with h5py.File(out, "r") as f:
        assert int(f.attrs["complete"]) == 1, f"{out} not marked complete"
        return [float(x) for x in f["series/t"][:]]


def check(label, t, interval, end):
    # The samples: every grid time k * interval before the end, then the end time (a grid
    # time within 1e-12 relative of the end time is the end: the run ends on it,
    # docs/output.md; not so in the cases here, where k * interval == end or is far off).
    expected = []
    k = 0
    while k * interval < end * (1.0 + 1e-12):
        expected.append(k * interval)
        k += 1
    if expected[-1] < end * (1.0 - 1e-12):
        expected.append(end)
    assert expected[-1] == end, f"{label}: the case's end time {end!r} is an ulp off the grid: choose another"
    assert t[-1] == end, f"{label}: t[-1] = {t[-1]!r}, the end time is {end!r}"
    assert len(t) == len(expected), f"{label}: {len(t)} samples {t!r}, expected {len(expected)} {expected!r}"
    off = [(k, t[k], expected[k]) for k in range(len(t)) if t[k] != expected[k]]
    assert not off, f"{label}: samples off their grid (k, t, expected): {off!r}"
    print(f"{label}: {len(t)} samples, t[-1] = {t[-1]!r} == end time {end!r}; every t[k] == k * {interval!r}")


def main(source):
    dem = os.environ.get("DEM_EXE")
    assert dem, "DEM_EXE must name the dem program (ctest sets it)"
    scene = os.path.join(source, "data", "scenes", "paper.toml")
    with open(scene, "rb") as f:
        toml = tomllib.load(f)
    frequency = float(toml["vibration"]["frequency"])
    interval = float(toml["output"]["series_interval"])
    cases = [("paper", 0.05, [])] + [(kind, 0.0123, ["integrator.dt=3.17e-8", f'integrator.kind="{kind}"'])
                                     for kind in ("fixed", "multirate", "hybrid")]
    failures = []
    with tempfile.TemporaryDirectory(prefix="dem_time_grid_") as tmp:
        for name, periods, overrides in cases:
            label = f"{name}, run.periods={periods} {' '.join(overrides)}".strip()
            t = run(dem, scene, os.path.join(tmp, f"{name}.h5"), [f"run.periods={periods}"] + overrides)
            try:
                check(label, t, interval, periods / frequency)
            except AssertionError as e:  # every case reported, then the verdict
                print(f"FAILED {e}")
                failures.append(label)
    assert not failures, f"{len(failures)} of {len(cases)} runs off their time grid: {failures}"


if __name__ == "__main__":
    main(sys.argv[1])
