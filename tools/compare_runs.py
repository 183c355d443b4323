#!/usr/bin/env python3
"""Compare two dem run files: the event logs (pairs, kinds, times) and, optionally, every
/series column and the last checkpoint's positions and velocities.

  /usr/bin/python3 tools/compare_runs.py A.h5 B.h5 [--time-tolerance 1e-12] [--bitwise]

Prints the number of events, the largest event-time difference and, with --bitwise, the
largest difference of every dataset compared; exits 1 when the logs differ (another pair,
kind or count, or a time apart by more than the tolerance) or, with --bitwise, when any
compared dataset is not bit for bit the same.
"""
import argparse
import sys

import h5py
import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--time-tolerance", type=float, default=1e-12, help="s (default 1e-12)")
    ap.add_argument("--bitwise", action="store_true", help="also require /series and the last checkpoint's state equal")
    args = ap.parse_args()
    failures = []
    with h5py.File(args.a, "r") as fa, h5py.File(args.b, "r") as fb:
        ea, eb = fa["events"], fb["events"]
        na, nb = ea["t"].shape[0], eb["t"].shape[0]
        print(f"events: {na} in {args.a}, {nb} in {args.b}")
        if na != nb:
            failures.append(f"event counts differ: {na} vs {nb}")
        else:
            for key in ("i", "j", "kind"):
                if not np.array_equal(ea[key][()], eb[key][()]):
                    k = int(np.argmax(ea[key][()] != eb[key][()]))
                    failures.append(f"events/{key} differs first at event {k}")
            dt = np.abs(ea["t"][()] - eb["t"][()])
            worst = float(dt.max()) if na else 0.0
            print(f"largest event-time difference: {worst:.3g} s (tolerance {args.time_tolerance:g} s)")
            if worst > args.time_tolerance:
                failures.append(f"event times differ by {worst:.3g} s")
        if args.bitwise:
            names = [f"series/{k}" for k in fa["series"]]
            last = sorted(fa["checkpoint"], key=int)[-1]
            names += [f"checkpoint/{last}/system/{k}" for k in ("position", "velocity")]
            for name in names:
                x, y = fa[name][()], fb[name][()]
                same = x.shape == y.shape and np.array_equal(x.view(np.uint64), y.view(np.uint64))
                diff = float(np.nanmax(np.abs(x - y))) if x.shape == y.shape and x.size else float("nan")
                print(f"{name}: {'bit for bit' if same else f'differs (largest {diff:.3g})'}")
                if not same:
                    failures.append(f"{name} differs")
    for f in failures:
        print("FAIL:", f)
    print("same" if not failures else "different")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
