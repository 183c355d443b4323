#!/usr/bin/python3
"""Checks what `dem study breakage` wrote in REPORT_DIR against an independent computation:
the window (t* >= FIT_FROM, up to the first sample with N/N0 <= 1/N0) and k_d (numpy's
least-squares polyfit of ln(N/N0) against t*) from breakage_series.csv, the fit of ln k_d
against phi, and the event log (one 'formed' per bond at t = 0, times within the run).

usage: check_breakage_study.py REPORT_DIR FIT_FROM N0 PERIODS
"""
import csv
import math
import os
import sys

import numpy as np


def read(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def main(report_dir, fit_from, n0, periods):
    series = read(os.path.join(report_dir, "breakage_series.csv"))
    fits = read(os.path.join(report_dir, "breakage_fits.csv"))
    events = read(os.path.join(report_dir, "breakage_events.csv"))
    md = open(os.path.join(report_dir, "breakage.md")).read()
    failures = []
    positive = {"bonds": [], "contacts": []}
    for fit in fits:
        phi, criterion = float(fit["phi"]), fit["criterion"]
        rows = [r for r in series if float(r["phi"]) == phi]
        t = np.array([float(r["t_star"]) for r in rows])
        frac = np.array([float(r[f"cluster_fraction_{criterion}"]) for r in rows])
        assert abs(t[-1] - periods) < 1e-6, f"phi {phi}: last sample at t* = {t[-1]}, expected {periods}"
        assert frac[0] == 1.0, f"phi {phi}: N/N0 = {frac[0]} at t = 0, expected 1"
        xs, ys = [], []
        for ti, fi in zip(t, frac):
            if ti < fit_from * (1 - 1e-9):
                continue
            xs.append(ti)
            ys.append(math.log(fi))
            if fi <= (1 + 1e-9) / n0:
                break
        assert int(fit["points"]) == len(xs), f"phi {phi} {criterion}: {fit['points']} points, expected {len(xs)}"
        k_d = float(fit["k_d"])
        if len(set(ys)) == 1:
            expected = 0.0
        else:
            expected = -np.polyfit(xs, ys, 1)[0]
        # Two least-squares solutions of the same 2 x 2 problem: round-off of the sums only.
        if abs(k_d - expected) > 1e-9 * max(1.0, abs(expected)):
            failures.append(f"phi {phi} {criterion}: k_d {k_d}, numpy {expected}")
        if k_d > 0:
            positive[criterion].append((phi, k_d))
        print(f"phi {phi:g} {criterion}: {len(xs)} points, k_d {k_d:.6g} (numpy {expected:.6g})")
    for criterion, pts in positive.items():
        if len(pts) >= 2:
            slope = np.polyfit([p for p, _ in pts], [math.log(k) for _, k in pts], 1)[0]
            text = f"{slope:.4g} phi"
            if text not in md:
                failures.append(f"by {criterion}: ln k_d slope {slope:.4g} not in breakage.md")
            print(f"ln k_d against phi by {criterion}: slope {slope:.4g}")
    for phi in sorted({float(f["phi"]) for f in fits}):
        mine = [e for e in events if float(e["phi"]) == phi]
        at_start = [e for e in mine if float(e["t_s"]) == 0.0]
        if not at_start or any(e["kind"] != "formed" for e in at_start):
            failures.append(f"phi {phi}: the bonds at t = 0 are not logged as formed")
        if any(not (0.0 <= float(e["t_star"]) <= periods * (1 + 1e-9)) for e in mine):
            failures.append(f"phi {phi}: an event outside the run")
        if any(int(e["i"]) >= int(e["j"]) for e in mine):
            failures.append(f"phi {phi}: an event with i >= j")
        print(f"phi {phi:g}: {len(mine)} events, {len(at_start)} bonds at t = 0")
    if failures:
        print("\n".join(failures))
        sys.exit(1)


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    main(sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]))
