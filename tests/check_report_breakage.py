#!/usr/bin/python3
"""Checks tools/report_breakage.py on a synthetic `dem study breakage` folder whose answers are
known: it writes the folder (make_study), runs the report on it and compares what the report
computed (bond_stats.csv, bond_survival.csv, event_rates.csv, bottom_first.csv,
integrator_comparison.csv, the figures, reproduction.md) with the generator's own values.
Then a reduced study (no phi = 5, no comparison integrator) must skip the figures it cannot
draw and say so, and a folder without kinetics.csv must be refused with exit status 2.

usage: check_report_breakage.py [REPORT_SCRIPT]    (default: tools/report_breakage.py next to tests/)

make_study(OUT, ...) can also be used alone to make a development folder:
    /usr/bin/python3 -c 'import sys; sys.path.insert(0, "tests"); import check_report_breakage as c; c.make_study("/tmp/out")'
"""
import csv
import math
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

D = 1e-4                        # m
PERIOD = 0.01                   # s
GAMMA = 2.5e-4                  # J/m^2
MASS = 1500 * math.pi * D ** 3 / 6
SURFACE = math.pi * D ** 2 * GAMMA   # pi d^2 gamma, J
SAMPLE = 0.005                  # periods
FIT_FROM = 0.02
PERIODS_LONG, PERIODS_SHORT = 2.0, 0.5
FIRST_ID = 1000
# As the study writes it: quoted, the inner quotes not escaped.
COMMAND = """dem study breakage --set 'particles.from_run="a,b.h5"' --replicas 3"""
BOTTOM_FIRST = ("lattice", "perturbed")   # protocols generated bottom-first; the others top-first


def agglomerate_offsets():
    """The paper's agglomerate: the 33 simple cubic sites within 2 d of the centre (offsets in d)."""
    return [(x, y, z) for z in range(-2, 3) for y in range(-2, 3) for x in range(-2, 3) if x * x + y * y + z * z <= 4]


def lattice_bonds(offsets):
    bonds = []
    for a in range(len(offsets)):
        for b in range(a + 1, len(offsets)):
            if sum((p - q) ** 2 for p, q in zip(offsets[a], offsets[b])) == 1:
                bonds.append((a, b))
    return bonds


def rupture_plan(protocol, integrator, phi, replica, bonds, offsets):
    """Per initial bond (index): list of (t*, kind) events after t = 0. The first rupture time
    rises with the bond's height for 'lattice' (bottom first) and falls with it for 'settled'."""
    plan = {}
    if phi < 1:
        # Intact: the bond between the centre and (1, 0, 0) (not a bridge) ruptures and re-forms.
        k = bonds.index((offsets.index((0, 0, 0)), offsets.index((1, 0, 0))))
        plan[k] = [(0.5 + 0.01 * replica, "ruptured"), (0.6 + 0.01 * replica, "formed")]
        return plan
    scale = (17.0 / phi) ** 0.5
    for k, (a, b) in enumerate(bonds):
        h = 0.5 * (offsets[a][2] + offsets[b][2])
        u = (h + 1.5) / 3.0 if protocol in BOTTOM_FIRST else (1.5 - h) / 3.0   # 0 .. 1, first .. last
        t = (0.004 + 0.08 * u) * scale + 0.001 * replica + 0.0003 * (k % 7)
        t = round(t, 6)
        ev = [(t, "ruptured")]
        if k % 10 == 0 or integrator == "fixed":
            ev += [(round(t + 0.01, 6), "formed"), (round(t + 0.02, 6), "ruptured")]
        plan[k] = ev
    return plan


def largest_cluster(n, edges):
    parent = list(range(n))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x
    for a, b in edges:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[ra] = rb
    counts = {}
    for x in range(n):
        r = find(x)
        counts[r] = counts.get(r, 0) + 1
    return max(counts.values())


def pooled_fit(t, ys, n0):
    """The study's pooled fit: on the mean curve, the window ending where replicas at N = 1 carry
    more than 2 % of the mean (dem/analysis/breakage_ensemble.hpp)."""
    mean = ys.mean(axis=0)
    share = np.where(ys <= (1 + 1e-9) / n0, ys, 0).mean(axis=0) / mean
    end = len(t)
    for i in range(len(t)):
        if t[i] >= FIT_FROM * (1 - 1e-9) and share[i] > 0.02:
            end = i + 1
            break
    return first_order_fit(t[:end], mean[:end], float("inf"))


def first_order_fit(t, y, n0):
    xs, ys = [], []
    for ti, yi in zip(t, y):
        if ti < FIT_FROM * (1 - 1e-9):
            continue
        xs.append(ti)
        ys.append(math.log(yi))
        if yi <= (1 + 1e-9) / n0:
            break
    if len(xs) < 3:
        return float("nan"), float("nan"), float("nan"), xs
    if max(ys) == min(ys):
        return 0.0, ys[0], float("nan"), xs
    slope, c = np.polyfit(xs, ys, 1)
    pred = c + slope * np.array(xs)
    ss = float(np.sum((np.array(ys) - pred) ** 2))
    tot = float(np.sum((np.array(ys) - np.mean(ys)) ** 2))
    return float(-slope), float(c), 1 - ss / tot, xs


def make_run(folder, protocol, integrator, phi, replica, offsets, bonds, arrival0):
    """Writes one run; returns the truth: per initial bond its pair, height, first rupture and counts."""
    periods = PERIODS_LONG if phi <= 2 else PERIODS_SHORT
    n = len(offsets)
    ids = [FIRST_ID + k for k in range(n)]
    plan = rupture_plan(protocol, integrator, phi, replica, bonds, offsets)
    events = [(0.0, ids[a], ids[b], "formed") for a, b in bonds]
    for k, ev in plan.items():
        a, b = bonds[k]
        for t, kind in ev:
            events.append((t, ids[a], ids[b], kind))
    events.sort(key=lambda e: e[0])
    times = np.round(np.arange(0, int(round(periods / SAMPLE)) + 1) * SAMPLE, 12)
    x0, y0 = 8 * D, 8 * D
    com_bed = (8 - 0.3 * (1 - np.exp(-times / 0.05)) + 0.05 * np.sin(2 * math.pi * times) if phi < 1
               else 8 + 16 * times)
    amplitude = phi   # particle KE / (pi d^2 gamma) after the energy has arrived
    series, agg = [], []
    for s, t in enumerate(times):
        active = set(range(len(bonds)))
        for k, ev in plan.items():
            state = True
            for te, kind in ev:
                if te <= t + 1e-12:
                    state = kind == "formed"
            if not state:
                active.discard(k)
        nb = largest_cluster(n, [bonds[k] for k in active]) / n
        frac_broken = 1 - len(active) / len(bonds)
        spread = 1 + 3 * frac_broken
        kes = []
        for k, (ox, oy, oz) in enumerate(offsets):
            h = oz / 2.0 if protocol in BOTTOM_FIRST else -oz / 2.0          # -1 .. 1, first .. last
            arrival = arrival0 + 0.01 * (h + 1)
            ke = amplitude * (1 + 0.1 * (k % 5)) / (1 + math.exp(-(t - arrival) / 0.002)) if t > 0 else 0.0
            v = math.sqrt(2 * ke * SURFACE / MASS)
            kes.append(ke)
            agg.append((t, ids[k], x0 + ox * D * spread, y0 + oy * D * spread, com_bed[s] * D + oz * D * spread,
                        0.0, 0.0, v, 0.5 * MASS * v * v / SURFACE))
        series.append((t, t * PERIOD, nb, nb, len(active), float(np.mean(kes)) / 4.0, com_bed[s]))
    run_id = f"{protocol}_{integrator}_phi{phi:g}_r{replica}"
    base = os.path.join(folder, "runs", run_id)
    os.makedirs(base, exist_ok=True)
    with open(os.path.join(base, "series.csv"), "w") as f:
        f.write("t_star,t_s,cluster_fraction_bonds,cluster_fraction_contacts,bond_count,ke_agglomerate_over_surface,"
                "com_z_over_d\n")
        for r in series:
            f.write(f"{r[0]:.17g},{r[1]:.17g},{r[2]:.17g},{r[3]:.17g},{r[4]},{r[5]:.17g},{r[6]:.17g}\n")
    with open(os.path.join(base, "events.csv"), "w") as f:
        f.write("t_s,t_star,i,j,kind,overlap_m,normal_velocity_m_per_s\n")
        for t, i, j, kind in events:
            vn = 0.0 if t == 0 else (0.01 + t if kind == "ruptured" else -0.01)
            f.write(f"{t * PERIOD:.17g},{t:.17g},{i},{j},{kind},{-9.857e-10 if kind == 'ruptured' else 0.0:.17g},"
                    f"{vn:.17g}\n")
    with open(os.path.join(base, "agglomerate.csv"), "w") as f:
        f.write("t_star,id,x_m,y_m,z_m,vx_m_per_s,vy_m_per_s,vz_m_per_s,ke_over_surface\n")
        for r in agg:
            f.write(",".join(f"{v:.17g}" if isinstance(v, float) else str(v) for v in r) + "\n")
    truth = []
    for k, (a, b) in enumerate(bonds):
        ev = plan.get(k, [])
        rup = [t for t, kind in ev if kind == "ruptured"]
        truth.append(dict(i=ids[a], j=ids[b], height=0.5 * (offsets[a][2] + offsets[b][2]),
                          first=rup[0] if rup else None, ruptures=len(rup),
                          reformations=sum(1 for _, kind in ev if kind == "formed")))
    row = dict(run_id=run_id, protocol=protocol, integrator=integrator, phi=phi, replica=replica,
               seed=1000 + replica, n0=n, periods=periods, wall_s=1.5 + replica, events=len(events),
               final_bonds=series[-1][4], final_contacts=series[-1][4])
    return row, np.array([r[0] for r in series]), np.array([r[2] for r in series]), truth


def make_study(folder, protocols=("lattice", "perturbed", "settled"), phis=(0.01, 5, 10, 17), replicas=3,
               compare="perturbed", arrival0=0.02):
    """Writes a small, schema-correct study folder (as `dem study breakage` does: the lattice,
    being deterministic, has one replica); compare: the protocol of the fixed-step comparison
    at phi = 17, or None; arrival0: t* at which the energy reaches the first particles (at or before
    the first sample: the order of arrival is not resolved). Returns the truth per run_id."""
    os.makedirs(folder, exist_ok=True)
    offsets = agglomerate_offsets()
    bonds = lattice_bonds(offsets)
    assert len(offsets) == 33 and len(bonds) == 60
    def count(p):
        return 1 if p == "lattice" else replicas
    jobs = [(p, "multirate", phi, r) for p in protocols for phi in phis for r in range(count(p))]
    if compare:
        jobs += [(compare, "fixed", 17, r) for r in range(count(compare))]
    rows, truth, curves = [], {}, {}
    for p, integ, phi, r in jobs:
        row, t, nb, tr = make_run(folder, p, integ, phi, r, offsets, bonds, arrival0)
        rows.append(row)
        truth[row["run_id"]] = dict(row=row, bonds=tr)
        curves.setdefault((p, integ, phi), []).append((t, nb))
    with open(os.path.join(folder, "runs.csv"), "w") as f:
        cols = list(rows[0])
        f.write(",".join(cols) + "\n")
        for row in rows:
            f.write(",".join(f"{row[c]:.17g}" if isinstance(row[c], float) else str(row[c]) for c in cols) + "\n")
    kin, fits, mean_rows = [], [], []
    rng = np.random.default_rng(7)
    for (p, integ, phi), runs in sorted(curves.items()):
        t = runs[0][0]
        ys = np.array([nb for _, nb in runs])
        mean = ys.mean(axis=0)
        one = len(ys) == 1   # one replica: no interval (NaN bounds), as the study writes it
        nan = float("nan")
        for crit in ("bonds", "contacts"):
            for k in range(len(t)):
                mean_rows.append((p, integ, phi, crit, t[k], mean[k], nan if one else ys[:, k].min(),
                                  nan if one else ys[:, k].max()))
            kd, c, r2, xs = pooled_fit(t, ys, 33)
            per = [first_order_fit(t, y, 33) for y in ys]
            for r, (k_r, c_r, r2_r, xs_r) in enumerate(per):
                fits.append((p, integ, phi, r, crit, 1, int(k_r == 0), k_r, 0.1, r2_r, xs_r[0], xs_r[-1], len(xs_r),
                             int(ys[r][-1] <= 1.5 / 33), 1, -10.0, -5.0))
            boot = [pooled_fit(t, ys[rng.integers(0, len(ys), len(ys))], 33)[0] for _ in range(200)]
            ks = np.array([k_r for k_r, *_ in per])
            finals = ys[:, -1]
            lo = (lambda v: nan) if one else (lambda v: v)
            kin.append((p, integ, phi, crit, len(ys), len(ys), kd, lo(np.percentile(boot, 2.5)),
                        lo(np.percentile(boot, 97.5)), r2, xs[0], xs[-1], len(xs), ks.mean(), lo(ks.min()),
                        lo(ks.max()), np.median([x[2] for x in per]), len(ys), len(ys), 1, -12.0, -6.0, nan,
                        finals.mean(), lo(finals.min()), lo(finals.max()),
                        int(np.sum(ys.min(axis=1) <= (1 + 1e-9) / 33))))
    with open(os.path.join(folder, "kinetics.csv"), "w") as f:
        f.write("protocol,integrator,phi,criterion,replicas,valid_fits,pooled_k_d,pooled_low,pooled_high,"
                "pooled_r_squared,pooled_t_first,pooled_t_last,pooled_points,mean_k_d,mean_low,mean_high,"
                "median_r_squared,first_order_wins,comparisons,pooled_first_order_wins,pooled_aic_first_order,"
                "pooled_aic_step,pooled_step_t_star,final_mean,final_low,final_high,broken_replicas\n")
        for r in kin:
            f.write(",".join(f"{v:.17g}" if isinstance(v, (float, np.floating)) else str(v) for v in r) + "\n")
    with open(os.path.join(folder, "replica_fits.csv"), "w") as f:
        f.write("protocol,integrator,phi,replica,criterion,valid,constant,k_d,k_d_stderr,r_squared,t_star_first,"
                "t_star_last,points,reached_broken,first_order_wins,aic_first_order,aic_step\n")
        for r in fits:
            f.write(",".join(f"{v:.17g}" if isinstance(v, (float, np.floating)) else str(v) for v in r) + "\n")
    with open(os.path.join(folder, "mean_series.csv"), "w") as f:
        f.write("protocol,integrator,phi,criterion,t_star,mean,low,high\n")
        for r in mean_rows:
            f.write(",".join(f"{v:.17g}" if isinstance(v, (float, np.floating)) else str(v) for v in r) + "\n")
    phi_rows = []
    for p in protocols:
        for crit in ("bonds", "contacts"):
            pts = [(r[2], r[6]) for r in kin if r[0] == p and r[1] == "multirate" and r[3] == crit and r[6] > 0]
            if len(pts) < 2:
                continue
            x = np.array([a for a, _ in pts])
            y = np.log([b for _, b in pts])
            slope, icpt = np.polyfit(x, y, 1)
            res = y - (icpt + slope * x)
            dof = len(pts) - 2
            s2 = float(res @ res) / dof if dof > 0 else float("nan")
            sxx = float(np.sum((x - x.mean()) ** 2))
            r2 = 1 - float(res @ res) / float(np.sum((y - y.mean()) ** 2))
            phi_rows.append((p, "multirate", crit, len(pts), slope, math.sqrt(s2 / sxx) if dof > 0 else float("nan"),
                             icpt, math.sqrt(s2 * (1 / len(pts) + x.mean() ** 2 / sxx)) if dof > 0 else float("nan"),
                             r2))
    with open(os.path.join(folder, "phi_fits.csv"), "w") as f:
        f.write("protocol,integrator,criterion,points,slope,slope_stderr,intercept,intercept_stderr,r_squared\n")
        for r in phi_rows:
            f.write(",".join(f"{v:.17g}" if isinstance(v, (float, np.floating)) else str(v) for v in r) + "\n")
    study = dict(command=f'"{COMMAND}"', wall_seconds=123.5, run_seconds_sum=99.0, runs=len(rows),
                 runs_this_time=len(rows), jobs=2, protocols=";".join(protocols), integrator="multirate",
                 compare_integrator="fixed" if compare else "", compare_phi=17 if compare else "",
                 compare_protocol=compare or "", replicas=replicas, low_phi_limit=2.0, perturbation_m=1e-12,
                 settling_scene="data/scenes/settling.toml",
                 phi_list=";".join(f"{p:g}" for p in phis), sample_t_star=SAMPLE, fit_from_t_star=FIT_FROM,
                 periods_long=PERIODS_LONG, periods_short=PERIODS_SHORT, n0=33, d_m=D, surface_energy_j_per_m2=GAMMA,
                 particle_mass_kg=MASS, period_s=PERIOD, date="2025-01-01T00:00:00Z")
    with open(os.path.join(folder, "study.csv"), "w") as f:
        f.write("key,value\n")
        for k, v in study.items():
            f.write(f"{k},{v:.17g}\n" if isinstance(v, float) else f"{k},{v}\n")
    return truth


# --- the checks -------------------------------------------------------------------------------

def read(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def g(x, p=3):
    return f"{x:.{p}g}"


class Checks:
    def __init__(self):
        self.failures = []
        self.count = 0

    def check(self, ok, what):
        self.count += 1
        if not ok:
            self.failures.append(what)


def is_png(path):
    with open(path, "rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n" and os.path.getsize(path) > 1000


def run_report(script, out, docs):
    return subprocess.run([sys.executable, script, out, docs], capture_output=True, text=True)


def full_study(script, tmp, c):
    out, docs = os.path.join(tmp, "out"), os.path.join(tmp, "docs")
    truth = make_study(out)
    p = run_report(script, out, docs)
    c.check(p.returncode == 0, f"report exit status {p.returncode}: {p.stderr[-2000:]}")
    if p.returncode != 0:
        return
    listed = [line for line in p.stdout.splitlines() if line.strip()]
    c.check(all(os.path.isfile(f) for f in listed), "a listed file does not exist")
    for name in ("bond_stats.csv", "bond_survival.csv", "event_rates.csv", "bottom_first.csv",
                 "integrator_comparison.csv"):
        c.check(os.path.join(out, name) in listed, f"{name} not listed on stdout")

    # bond_stats: first ruptures, lifetimes, counts and heights are the generator's.
    stats = read(os.path.join(out, "bond_stats.csv"))
    by_run = {}
    for r in stats:
        key = (r["protocol"], r["integrator"], float(r["phi"]), int(r["replica"]))
        by_run.setdefault(key, {})[(int(r["i"]), int(r["j"]))] = r
    checked = 0
    for tr in truth.values():
        row = tr["row"]
        mine = by_run.get((row["protocol"], row["integrator"], float(row["phi"]), row["replica"]), {})
        c.check(len(mine) == 60, f"{row['run_id']}: {len(mine)} bonds in bond_stats.csv, expected 60")
        for b in tr["bonds"]:
            r = mine.get((b["i"], b["j"]))
            if r is None:
                c.check(False, f"{row['run_id']}: bond {b['i']}-{b['j']} missing")
                continue
            c.check(r["initial"] == "1" and float(r["formed_t_star"]) == 0.0, f"{row['run_id']}: initial flag")
            if b["first"] is None:
                c.check(r["first_rupture_t_star"] == "", f"{row['run_id']}: a never-ruptured bond has a rupture")
                c.check(abs(float(r["lifetime_periods"]) - row["periods"]) < 1e-12, "censored lifetime != run length")
            else:
                c.check(abs(float(r["first_rupture_t_star"]) - b["first"]) < 1e-12,
                        f"{row['run_id']} {b['i']}-{b['j']}: first rupture {r['first_rupture_t_star']} != {b['first']}")
                c.check(abs(float(r["lifetime_periods"]) - b["first"]) < 1e-12, f"{row['run_id']}: lifetime")
                c.check(abs(float(r["rupture_normal_velocity_m_per_s"]) - (0.01 + b["first"])) < 1e-12,
                        f"{row['run_id']}: rupture normal velocity")
            c.check(int(r["ruptures"]) == b["ruptures"] and int(r["reformations"]) == b["reformations"],
                    f"{row['run_id']} {b['i']}-{b['j']}: ruptures/reformations {r['ruptures']}/{r['reformations']}, "
                    f"expected {b['ruptures']}/{b['reformations']}")
            c.check(abs(float(r["height_over_d"]) - b["height"]) < 1e-9,
                    f"{row['run_id']}: height {r['height_over_d']} != {b['height']}")
            checked += 1
    print(f"bond_stats.csv: {checked} bonds checked against the generator")

    # survival at times between events: the replica mean of the share not yet ruptured.
    surv = read(os.path.join(out, "bond_survival.csv"))
    for (p, phi) in (("perturbed", 17.0), ("settled", 10.0), ("lattice", 0.01), ("lattice", 17.0)):
        runs = [tr for tr in truth.values() if tr["row"]["protocol"] == p and tr["row"]["integrator"] == "multirate"
                and tr["row"]["phi"] == phi]
        rows = [r for r in surv if r["protocol"] == p and r["integrator"] == "multirate" and float(r["phi"]) == phi]
        for r in rows[:: max(1, len(rows) // 15)]:
            t = float(r["t_star"])
            expected = np.mean([np.mean([b["first"] is None or b["first"] > t for b in tr["bonds"]]) for tr in runs])
            c.check(abs(float(r["surviving_fraction"]) - expected) < 1e-12,
                    f"survival {p} phi {phi} t* {t}: {r['surviving_fraction']}, expected {expected}")
            if len(runs) == 1:
                c.check(r["low"] == "nan" and r["high"] == "nan", f"survival {p}: a band from one replica")
            else:
                c.check(float(r["low"]) <= float(r["surviving_fraction"]) + 1e-12 <= float(r["high"]) + 2e-12,
                        f"survival band at {t} does not contain the mean")
        print(f"bond_survival.csv {p} phi {phi}: {len(rows)} times, checked every {max(1, len(rows) // 15)}th")

    # event rates: rate x bin width adds up to the mean number of ruptures (and re-formations) per replica.
    rates = read(os.path.join(out, "event_rates.csv"))
    for (p, integ, phi) in (("lattice", "multirate", 17.0), ("perturbed", "fixed", 17.0),
                            ("settled", "multirate", 0.01)):
        rows = [r for r in rates if (r["protocol"], r["integrator"], float(r["phi"])) == (p, integ, phi)]
        starts = [float(r["t_star_bin_start"]) for r in rows]
        width = starts[1] - starts[0]
        runs = [tr for tr in truth.values() if (tr["row"]["protocol"], tr["row"]["integrator"],
                                                 tr["row"]["phi"]) == (p, integ, phi)]
        want_r = np.mean([sum(b["ruptures"] for b in tr["bonds"]) for tr in runs])
        want_f = np.mean([sum(b["reformations"] for b in tr["bonds"]) for tr in runs])
        got_r = sum(float(r["ruptures_per_period"]) for r in rows) * width
        got_f = sum(float(r["formations_per_period"]) for r in rows) * width
        c.check(abs(got_r - want_r) < 1e-9 and abs(got_f - want_f) < 1e-9,
                f"event rates {p} {integ} {phi}: {got_r}/{got_f} events, expected {want_r}/{want_f}")
    print("event_rates.csv: totals match the generator")

    # bottom first: lattice and perturbed built bottom-first, settled top-first.
    bf = {(r["protocol"], r["integrator"], float(r["phi"])): r for r in read(os.path.join(out, "bottom_first.csv"))}
    for phi in (5.0, 10.0, 17.0):
        for p, halves in (("lattice", ("22", "22", "16")), ("perturbed", ("66", "66", "48"))):
            b = bf[(p, "multirate", phi)]
            c.check((b["lower_bonds"], b["upper_bonds"], b["middle_bonds"]) == halves,
                    f"{p} phi {phi}: halves {b['lower_bonds']}/{b['upper_bonds']}/{b['middle_bonds']}, expected "
                    f"{'/'.join(halves)} (22/22/16 per replica)")
            runs = [tr for tr in truth.values() if tr["row"]["protocol"] == p and tr["row"]["integrator"] ==
                    "multirate" and tr["row"]["phi"] == phi]
            lower = [b_["first"] for tr in runs for b_ in tr["bonds"] if b_["height"] < 0]
            upper = [b_["first"] for tr in runs for b_ in tr["bonds"] if b_["height"] > 0]
            c.check(abs(float(b["lower_median_first_rupture_t_star"]) - float(np.median(lower))) < 1e-12 and
                    abs(float(b["upper_median_first_rupture_t_star"]) - float(np.median(upper))) < 1e-12,
                    f"{p} phi {phi}: medians {b['lower_median_first_rupture_t_star']} "
                    f"{b['upper_median_first_rupture_t_star']}, expected {np.median(lower)} {np.median(upper)}")
            c.check(b["rupture_lower_first"] == "1" and float(b["rupture_p_lower_first"]) < 1e-6,
                    f"{p} phi {phi}: bottom bonds break first not found (p {b['rupture_p_lower_first']})")
            c.check(b["ke_lower_higher"] == "1" and float(b["lower_mean_ke_over_surface"]) >
                    float(b["upper_mean_ke_over_surface"]), f"{p} phi {phi}: bottom KE first not found")
        sett = bf[("settled", "multirate", phi)]
        c.check(sett["rupture_lower_first"] == "0" and sett["ke_lower_higher"] == "0" and
                float(sett["rupture_p_lower_first"]) > 0.5, f"settled phi {phi}: bottom first wrongly found")
    print("bottom_first.csv: lattice and perturbed bottom first, settled top first, as generated")

    # fixed against multirate: ruptures per bond 1.1 (6 of 60 bonds twice) against 2 (every bond twice).
    comp = read(os.path.join(out, "integrator_comparison.csv"))
    rpb = next(r for r in comp if r["quantity"] == "ruptures per bond")
    c.check(abs(float(rpb["main_value"]) - 1.1) < 1e-12 and abs(float(rpb["compare_value"]) - 2.0) < 1e-12,
            f"ruptures per bond {rpb['main_value']} / {rpb['compare_value']}, expected 1.1 / 2")
    c.check(rpb["cis_overlap"] == "0" and abs(float(rpb["bias_percent"]) - 100 * 0.9 / 1.1) < 1e-9,
            f"ruptures per bond: overlap {rpb['cis_overlap']}, bias {rpb['bias_percent']}")
    surv_row = next(r for r in comp if r["quantity"].startswith("survival"))
    c.check(float(surv_row["main_value"]) == float(surv_row["compare_value"]) and surv_row["cis_overlap"] == "1",
            "the survival of the initial bonds (same first ruptures) differs between the integrators")
    print("integrator_comparison.csv: ruptures per bond 1.1 against 2.0, bias 81.8 %")

    # figures
    figs = os.path.join(docs, "figures")
    expected = ["fixed_vs_multirate.png"] + [f"{stem}_{p}.png" for p in ("lattice", "perturbed", "settled") for stem in
                                              ("fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "bond_survival",
                                               "event_rates", "bottom_first")]
    for name in expected:
        path = os.path.join(figs, name)
        c.check(os.path.isfile(path) and is_png(path), f"figure {name} missing or not a PNG")
    print(f"figures: {len(expected)} expected PNGs checked")

    # reproduction.md
    md = open(os.path.join(docs, "reproduction.md")).read()
    c.check("DESIGN" not in md, "reproduction.md mentions DESIGN")
    c.check(f"`{COMMAND}`" in md and "123.5 s" in md, "the command or the wall time is missing")
    c.check("| the paper's claim | `lattice` | `perturbed` | `settled` |" in md, "the claims table header is missing")
    claim_rows = [line for line in md.splitlines() if line.startswith("| (")]
    c.check(len(claim_rows) == 6, f"{len(claim_rows)} claim rows, expected 6")
    if len(claim_rows) == 6:
        c.check(claim_rows[0].count("**holds**") == 3, "claim 1 (intact at phi = 0.01) should hold for all three")
        c.check(claim_rows[1].count("**holds**") == 3, "claim 2 (complete break-up) should hold for all three")
        cells = claim_rows[5].split(" | ")
        c.check(cells[1].endswith("**holds**") and cells[2].endswith("**holds**")
                and cells[3].rstrip(" |").endswith("**does not hold**"), f"claim 6 verdicts wrong: {claim_rows[5]}")
        c.check(claim_rows[4].count("**holds**") == 3, "claim 5 (KE above the surface energy) should hold for all")
    kin = {(r["protocol"], r["integrator"], float(r["phi"]), r["criterion"]): r
           for r in read(os.path.join(out, "kinetics.csv"))}
    for key in (("perturbed", "multirate", 17.0, "bonds"), ("settled", "multirate", 5.0, "contacts")):
        k = kin[key]
        text = f"{g(float(k['pooled_k_d']))} [{g(float(k['pooled_low']))}, {g(float(k['pooled_high']))}]"
        c.check(text in md, f"pooled k_d {text} of {key} not in reproduction.md")
    k = kin[("lattice", "multirate", 17.0, "bonds")]   # one replica: the value, no interval
    c.check(f"| 17 | 1 | {g(float(k['pooled_k_d']))} | {g(float(k['mean_k_d']))} |" in md,
            "the one-replica lattice row at phi = 17 is not in the kinetics table as value without interval")
    c.check("Cross-check: the pooled k_d recomputed here from the runs' series.csv (the same model) differs from "
            "kinetics.csv by at most 0 (relative)" in md, "the pooled k_d recomputed differs from the generator's")
    for r in read(os.path.join(out, "phi_fits.csv")):
        text = f"slope {g(float(r['slope']))} ± {g(float(r['slope_stderr']), 2)}"
        c.check(text in md, f"phi fit '{text}' of {r['protocol']} {r['criterion']} not in reproduction.md")
    c.check("**they differ** in " in md and "ruptures per bond (bias 81.8" in md, "integrator verdict missing")
    for name in expected:
        c.check(f"(figures/{name})" in md, f"{name} not linked from reproduction.md")
    print("reproduction.md: claims table, kinetics numbers, phi fits, verdicts, figure list")


def reduced_study(script, tmp, c):
    """The lattice alone (one replica), phi = 0.01 and 17, compared with fixed at phi = 17."""
    out, docs = os.path.join(tmp, "small"), os.path.join(tmp, "small_docs")
    make_study(out, protocols=("lattice",), phis=(0.01, 17), replicas=2, compare="lattice", arrival0=0.0)
    p = run_report(script, out, docs)
    c.check(p.returncode == 0, f"reduced study: exit status {p.returncode}: {p.stderr[-2000:]}")
    if p.returncode != 0:
        return
    figs = os.path.join(docs, "figures")
    for name in ("fig5_lattice.png", "fig3_lattice.png"):
        c.check(not os.path.exists(os.path.join(figs, name)), f"reduced study: {name} drawn without its data")
    for name in ("fig2_lattice.png", "fig4_lattice.png", "fig6_lattice.png", "fig7_lattice.png",
                 "fixed_vs_multirate.png"):
        c.check(is_png(os.path.join(figs, name)), f"reduced study: {name} missing")
    md = open(os.path.join(docs, "reproduction.md")).read()
    c.check("`figures/fig5_lattice.png`: not drawn: phi = 5 was not run" in md, "reduced study: fig5 skip not reported")
    c.check("`figures/fig3_lattice.png`: not drawn: phi = 10 was not run" in md, "reduced study: fig3 skip not reported")
    claim4 = next((line for line in md.splitlines() if line.startswith("| (4)")), "")
    c.check("**not tested**" in claim4, f"reduced study: claim 4 with 2 phi should be not tested: {claim4[-120:]}")
    c.check("Verdict: **undecided**" in md and "ruptures per bond: no interval (one replica on a side) and a "
            "difference of 81.8 %" in md, "reduced study: one replica each, yet a verdict")
    claim6 = next((line for line in md.splitlines() if line.startswith("| (6)")), "")
    c.check("not resolved: the onset is the first sample after t = 0 in 1/1 replicas" in claim6
            and claim6.endswith("**partly** |"), f"reduced study: energy at the first sample: {claim6[-160:]}")
    bf = read(os.path.join(out, "bottom_first.csv"))
    c.check(all(r["onset_at_first_sample"] == "1" for r in bf if float(r["phi"]) == 17),
            "reduced study: onset_at_first_sample not counted")
    comp = read(os.path.join(out, "integrator_comparison.csv"))
    rpb = next(r for r in comp if r["quantity"] == "ruptures per bond")
    c.check(rpb["cis_overlap"] == "" and rpb["agree"] == "" and rpb["main_low"] == "nan" and
            abs(float(rpb["bias_percent"]) - 100 * 0.9 / 1.1) < 1e-9, f"reduced study: one-replica comparison {rpb}")
    fin = next(r for r in comp if r["quantity"] == "final N/N0 by bonds")
    c.check(fin["agree"] == "1", f"reduced study: equal final N/N0 without intervals should agree: {fin}")
    print("reduced study: skipped figures reported, claim 4 not tested, one-replica comparison undecided, "
          "energy arrival within one sample not taken as evidence")


def bare_study(script, tmp, c):
    """One protocol, no comparison integrator."""
    out, docs = os.path.join(tmp, "bare"), os.path.join(tmp, "bare_docs")
    make_study(out, protocols=("settled",), phis=(0.01, 17), replicas=2, compare=None)
    p = run_report(script, out, docs)
    c.check(p.returncode == 0, f"bare study: exit status {p.returncode}: {p.stderr[-2000:]}")
    if p.returncode != 0:
        return
    c.check(not os.path.exists(os.path.join(docs, "figures", "fixed_vs_multirate.png")),
            "bare study: fixed_vs_multirate.png drawn without a comparison integrator")
    c.check(not os.path.exists(os.path.join(out, "integrator_comparison.csv")),
            "bare study: integrator_comparison.csv written without a comparison integrator")
    md = open(os.path.join(docs, "reproduction.md")).read()
    c.check("`figures/fixed_vs_multirate.png`: not drawn: the study ran no comparison integrator" in md,
            "bare study: comparison skip not reported")
    c.check("Not run: the study ran no comparison integrator." in md, "bare study: no comparison section note")
    print("bare study: no comparison, said so")


def broken_folder(script, tmp, c):
    out = os.path.join(tmp, "bare")
    docs = os.path.join(tmp, "refused_docs")
    victim = sorted(os.listdir(os.path.join(out, "runs")))[0]
    os.remove(os.path.join(out, "runs", victim, "agglomerate.csv"))
    p = run_report(script, out, docs)
    c.check(p.returncode == 2 and "agglomerate.csv" in p.stderr, f"missing run file: exit {p.returncode}, {p.stderr}")
    shutil.rmtree(os.path.join(out, "runs", victim))
    os.remove(os.path.join(out, "kinetics.csv"))
    p = run_report(script, out, docs)
    c.check(p.returncode == 2 and "kinetics.csv" in p.stderr, f"missing kinetics.csv: exit {p.returncode}, {p.stderr}")
    p = run_report(script, os.path.join(tmp, "nowhere"), docs)
    c.check(p.returncode == 2 and "no such folder" in p.stderr, f"missing folder: exit {p.returncode}")
    c.check(not os.path.exists(docs), "a refused report wrote into DOCS")
    print("refusals: a missing run file, kinetics.csv or folder give exit status 2 and write nothing")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    script = sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "tools", "report_breakage.py")
    c = Checks()
    with tempfile.TemporaryDirectory() as tmp:
        full_study(script, tmp, c)
        reduced_study(script, tmp, c)
        bare_study(script, tmp, c)
        broken_folder(script, tmp, c)
    if c.failures:
        print(f"{len(c.failures)} of {c.count} checks failed:")
        for f in c.failures[:40]:
            print("  " + f)
        sys.exit(1)
    print(f"all {c.count} checks passed")


if __name__ == "__main__":
    main()
