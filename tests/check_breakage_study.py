#!/usr/bin/python3
"""Checks what `dem study breakage` wrote in OUT against an independent computation from the
run files it wrote (numpy, scipy):

- each replica's first-order fit (replica_fits.csv): the window (t* >= fit_from, up to the
  first sample with N/N0 <= 1/N0 included) and k_d = -slope of numpy's polyfit of ln(N/N0);
- the replica-mean curve (mean_series.csv) and the pooled fit on it (kinetics.csv), its window
  ending where the replicas at N = 1 carry more than 2 % of the mean;
- the model comparison on the mean curve: AIC of the line against the best step-then-plateau;
- ln k_d against phi (phi_fits.csv) against scipy.stats.linregress, with both standard errors;
- the bootstrap intervals are ordered and contain the pooled estimate where there is spread;
- the event log of every run: the agglomerate's bonds at t = 0 (60 for the perturbed lattice);
- with a second folder SERIAL (the same study with --jobs 1): every file is identical.

usage: check_breakage_study.py OUT [SERIAL]
"""
import csv
import filecmp
import math
import os
import sys

import numpy as np
from scipy import stats


def read(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def info(out):
    return {r["key"]: r["value"] for r in read(os.path.join(out, "study.csv"))}


def window(t, f, fit_from, floor):
    idx = []
    for k, (ti, fi) in enumerate(zip(t, f)):
        if ti < fit_from * (1 - 1e-12) - 1e-15:
            continue
        idx.append(k)
        if fi <= floor:
            break
    return idx


def line(t, f, idx):
    x, y = np.array(t)[idx], np.log(np.array(f)[idx])
    slope, intercept = np.polyfit(x, y, 1)
    return -slope, intercept


def aic_pair(t, y):
    """AIC of the first-order line and of the best step (or plateau) on ln N (y)."""
    n = len(y)
    floor = 1e-12 * n
    slope, intercept = np.polyfit(t, y, 1)
    rss_line = float(np.sum((y - (intercept + slope * t)) ** 2))
    rss_plateau = float(np.sum((y - y.mean()) ** 2))
    best = math.inf
    for s in range(1, n):
        a, b = y[:s], y[s:]
        best = min(best, float(np.sum((a - a.mean()) ** 2) + np.sum((b - b.mean()) ** 2)))
    aic = lambda rss, p: n * math.log(max(rss, floor) / n) + 2 * p
    return aic(rss_line, 2), min(aic(best, 3), aic(rss_plateau, 1))


def main(out, serial=None):
    failures = []

    def check(cond, what):
        if not cond:
            failures.append(what)

    meta = info(out)
    fit_from = float(meta["fit_from_t_star"])
    runs = read(os.path.join(out, "runs.csv"))
    kinetics = read(os.path.join(out, "kinetics.csv"))
    replica_fits = read(os.path.join(out, "replica_fits.csv"))
    mean_series = read(os.path.join(out, "mean_series.csv"))
    phi_fits = read(os.path.join(out, "phi_fits.csv"))
    check(len(runs) > 0, "no runs")
    series = {}
    for r in runs:
        rows = read(os.path.join(out, "runs", r["run_id"], "series.csv"))
        series[r["run_id"]] = rows
        events = read(os.path.join(out, "runs", r["run_id"], "events.csv"))
        at_start = [e for e in events if float(e["t_s"]) == 0.0]
        check(all(e["kind"] == "formed" for e in at_start), f"{r['run_id']}: a rupture at t = 0")
        bonds0 = float(rows[0]["bond_count"])
        check(len(at_start) == bonds0, f"{r['run_id']}: {len(at_start)} bonds formed at t = 0, series says {bonds0}")
        if r["protocol"] == "perturbed":
            check(len(at_start) == 60, f"{r['run_id']}: {len(at_start)} bonds at t = 0, the lattice has 60")
            check(float(rows[0]["cluster_fraction_bonds"]) == 1.0, f"{r['run_id']}: N/N0 at t = 0 is not 1")
        t_last = float(rows[-1]["t_star"])
        check(abs(t_last - float(r["periods"])) < 1e-6, f"{r['run_id']}: last sample at t* = {t_last}")
        for e in events:
            check(0.0 <= float(e["t_star"]) <= float(r["periods"]) + 1e-6, f"{r['run_id']}: event outside the run")

    checked = 0
    for k in kinetics:
        key = (k["protocol"], k["integrator"], k["phi"])
        crit = k["criterion"]
        group = [r for r in runs if (r["protocol"], r["integrator"], r["phi"]) == key]
        n0 = int(group[0]["n0"])
        floor = (1 + 1e-9) / n0
        t = np.array([float(x["t_star"]) for x in series[group[0]["run_id"]]])
        fr = np.array([[float(x[f"cluster_fraction_{crit}"]) for x in series[r["run_id"]]] for r in group])
        # Per replica.
        for r, f in zip(group, fr):
            row = [x for x in replica_fits if (x["protocol"], x["integrator"], x["phi"], x["replica"], x["criterion"])
                   == key + (r["replica"], crit)][0]
            idx = window(t, f, fit_from, floor)
            if len(idx) < 3:
                check(row["valid"] == "0", f"{key} {crit} r{r['replica']}: a fit on {len(idx)} points")
                continue
            if np.all(f[idx] == f[idx][0]):
                check(row["constant"] == "1" and float(row["k_d"]) == 0.0, f"{key} {crit}: constant series not k_d = 0")
                continue
            kd, _ = line(t, f, idx)
            # numpy's polyfit against the C++ centred sums: round-off, far below 1e-9 relative.
            check(abs(float(row["k_d"]) - kd) <= 1e-9 * max(abs(kd), 1e-12) + 1e-12,
                  f"{key} {crit} r{r['replica']}: k_d {row['k_d']} vs numpy {kd}")
            check(int(row["points"]) == len(idx), f"{key} {crit}: window of {row['points']} points, numpy {len(idx)}")
            checked += 1
        # The mean curve, exact to the digits written (%.9g).
        m = fr.mean(axis=0)
        ms = [x for x in mean_series if (x["protocol"], x["integrator"], x["phi"], x["criterion"]) == key + (crit,)]
        check(len(ms) == len(t), f"{key} {crit}: mean series of {len(ms)} samples, runs have {len(t)}")
        for x, mi in zip(ms, m):
            check(abs(float(x["mean"]) - mi) <= 1e-8 * mi, f"{key} {crit}: mean {x['mean']} vs {mi}")
        # The pooled fit on the mean curve.
        idx = []
        for i in range(len(t)):
            if t[i] < fit_from * (1 - 1e-12) - 1e-15:
                continue
            idx.append(i)
            share = fr[:, i][fr[:, i] <= floor].sum() / fr[:, i].sum()
            if share > 0.02:
                break
        pooled = float(k["pooled_k_d"])
        if len(idx) >= 3 and not np.all(m[idx] == m[idx][0]):
            kd, _ = line(t, m, idx)
            check(abs(pooled - kd) <= 1e-9 * abs(kd) + 1e-12, f"{key} {crit}: pooled k_d {pooled} vs numpy {kd}")
            a_line, a_step = aic_pair(t[idx], np.log(m[idx]))
            check(abs(float(k["pooled_aic_first_order"]) - a_line) < 1e-6 * max(1.0, abs(a_line)),
                  f"{key} {crit}: AIC of the line {k['pooled_aic_first_order']} vs {a_line}")
            check(abs(float(k["pooled_aic_step"]) - a_step) < 1e-6 * max(1.0, abs(a_step)),
                  f"{key} {crit}: AIC of the step {k['pooled_aic_step']} vs {a_step}")
            check(int(k["pooled_first_order_wins"]) == int(a_line < a_step), f"{key} {crit}: the model comparison")
            lo, hi = float(k["pooled_low"]), float(k["pooled_high"])
            check(lo <= hi, f"{key} {crit}: interval [{lo}, {hi}]")
            if len(group) >= 2 and hi > lo:
                check(lo <= pooled <= hi, f"{key} {crit}: pooled {pooled} outside its interval [{lo}, {hi}]")
            checked += 1
        fm = fr[:, -1].mean()
        check(abs(float(k["final_mean"]) - fm) <= 1e-8 * fm, f"{key} {crit}: final mean {k['final_mean']} vs {fm}")

    # ln k_d against phi over the positive pooled k_d.
    for pf in phi_fits:
        rows = [k for k in kinetics if (k["protocol"], k["integrator"], k["criterion"]) ==
                (pf["protocol"], pf["integrator"], pf["criterion"]) and float(k["pooled_k_d"]) > 0]
        phi = np.array([float(k["phi"]) for k in rows])
        y = np.log([float(k["pooled_k_d"]) for k in rows])
        check(int(pf["points"]) == len(rows), f"{pf}: {pf['points']} points, {len(rows)} positive k_d")
        if len(rows) >= 2:
            lr = stats.linregress(phi, y)
            check(abs(float(pf["slope"]) - lr.slope) <= 1e-9 * max(1, abs(lr.slope)), f"{pf}: slope vs {lr.slope}")
            check(abs(float(pf["intercept"]) - lr.intercept) <= 1e-9 * max(1, abs(lr.intercept)),
                  f"{pf}: intercept vs {lr.intercept}")
            if len(rows) >= 3:
                check(abs(float(pf["slope_stderr"]) - lr.stderr) <= 1e-7 * max(1e-9, lr.stderr), f"{pf}: slope stderr")
                check(abs(float(pf["intercept_stderr"]) - lr.intercept_stderr) <= 1e-7 * max(1e-9, lr.intercept_stderr),
                      f"{pf}: intercept stderr vs {lr.intercept_stderr}")
            checked += 1
    check(checked > 0, "nothing was compared")

    if serial:
        names = ["runs.csv", "kinetics.csv", "replica_fits.csv", "mean_series.csv", "phi_fits.csv"]
        for r in runs:
            for f in ("series.csv", "events.csv", "agglomerate.csv"):
                names.append(os.path.join("runs", r["run_id"], f))
        for name in names:
            a, b = os.path.join(out, name), os.path.join(serial, name)
            if name == "runs.csv":  # wall times differ
                strip = lambda p: [{k: v for k, v in row.items() if k != "wall_s"} for row in read(p)]
                check(strip(a) == strip(b), f"{name} differs between --jobs 2 and --jobs 1")
            else:
                check(filecmp.cmp(a, b, shallow=False), f"{name} differs between --jobs 2 and --jobs 1")

    for f in failures:
        print("FAIL:", f)
    print(f"check_breakage_study: {len(runs)} runs, {checked} fits compared with numpy/scipy, "
          f"{len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    sys.exit(main(*sys.argv[1:]))
