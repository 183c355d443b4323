#!/usr/bin/python3
"""Turns the folder written by `dem study breakage` (ensembles of replicas per initial-state
protocol and phi) into per-bond statistics, the paper's figures and DOCS/reproduction.md.

usage: report_breakage.py OUT [DOCS]        (DOCS defaults to docs)

Reads OUT/study.csv, runs.csv, runs/<run_id>/{series,events,agglomerate}.csv, kinetics.csv,
mean_series.csv (required) and replica_fits.csv, phi_fits.csv (optional). Writes
OUT/bond_stats.csv, bond_survival.csv, event_rates.csv, bottom_first.csv,
integrator_comparison.csv (when the study ran a comparison integrator), DOCS/figures/*.png
and DOCS/reproduction.md; prints the list of files written. Exit status 2 when OUT lacks a
required file or column.

Every number in reproduction.md is read or computed from OUT; the paper's statements are
quoted as claims. Confidence intervals are 95 % percentile bootstraps over replicas
(BOOTSTRAP resamples, seeded from the quantity's name so that a rerun gives the same
figures); fractions of replicas use the Clopper-Pearson interval.
"""
import csv
import math
import os
import sys
import zlib

import numpy as np
from scipy import stats

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

# --- settings (every rule below is printed in reproduction.md from these constants) -----
BOOTSTRAP = 2000            # bootstrap resamples over replicas
LEVEL = 0.95                # confidence level of every interval
MIDDLE_TOL_D = 1e-3         # |height| below this (in d) is "middle": neither lower nor upper half
KE_ONSET = 1e-3             # onset sample: agglomerate mean KE / (pi d^2 gamma) first above this
INTACT_LOW = 0.9            # claim 1: intact when the CI of the final mean N/N0 (bonds) lies above this
EN_BLOC_D = 1.0             # claim 1: en bloc when the agglomerate's height relative to the bed's COM
                            #          changes by less than this (in d, upper CI) over the run
COLLAPSE_D = 0.05           # claim 1: the bed collapses when its mean COM falls this far (d) below
                            #          its start within the first period
BREAKUP_PHI = 5.0           # claims 2, 3, 5, 6 are judged at phi >= this (the paper's break-up regime)
R2_FIRST_ORDER = 0.9        # claim 3: pooled R^2 at least this ...
                            #          ... and first order beats the step model in most replicas
R2_LINEAR = 0.9             # claim 4: ln k_d against phi at least this R^2, >= 3 points, slope CI > 0
P_VALUE = 0.05              # claim 6: one-sided Mann-Whitney p below this
EQUIVALENT_PERCENT = 1.0    # integrators: values within this (in %) agree even when their intervals do not
                            # overlap (identical replicas give zero-width intervals; one replica, none)
BROKEN_TOL = 1e-9           # N/N0 <= (1 + tol)/N0 is "broken" (one particle)
MEAN_FLOOR_SHARE = 0.02     # the study's pooled window ends where replicas at N = 1 carry more than
                            # this share of the mean curve (dem/analysis/breakage_ensemble.hpp)

def protocol_meaning(name, study):
    n0 = study.get("n0", "N0")
    size = study.get("perturbation_m", "").strip()
    size = f"about {g(fnum(size))} m" if finite(fnum(size)) else "a tiny amount"
    settling = study.get("settling_scene", "").strip()
    return {
        "lattice": "the paper's scene as written: a perfect simple cubic lattice at exact contact, the wall at "
                   "full speed at t = 0 (deterministic, so one replica)",
        "perturbed": f"the same lattice with every position displaced by {size} (seeded per replica): symmetry "
                     "breaking far below every energy scale, all agglomerate bonds present at t = 0",
        "settled": f"the bed first settled under gravity on a wall at rest{f' (`{settling}`)' if settling else ''}; "
                   f"the {g(fnum(n0))} particles nearest the bed's centre particle then become the agglomerate, "
                   "bonded where they touch; the wall starts at rest at its lowest point",
    }.get(name, "(no description in this script)")
INTEGRATOR_WHY = {
    "multirate": "it sub-steps the JKR pairs adaptively inside the bed's step and locates every bond "
                 "formation and rupture as an event, so the bond physics does not depend on the step "
                 "(docs/physics.md, \"Time stepping\"; its cost and accuracy against the fixed step: "
                 "docs/work_precision.md)",
    "hybrid": "multirate (JKR events located) plus exact ballistic free flight for particles that cannot "
              "touch anything (docs/physics.md, \"Time stepping\"; docs/work_precision.md)",
    "fixed": "velocity Verlet at a fixed step; bond events are found at the step after they happen, so the "
             "bond physics depends on the step (docs/physics.md, \"Time stepping\")",
}

REQUIRED = {
    "runs.csv": ["run_id", "protocol", "integrator", "phi", "replica", "n0", "periods", "wall_s"],
    "kinetics.csv": ["protocol", "integrator", "phi", "criterion", "replicas", "pooled_k_d", "pooled_low",
                     "pooled_high", "pooled_r_squared", "pooled_t_first", "pooled_t_last", "mean_k_d",
                     "mean_low", "mean_high", "median_r_squared", "first_order_wins", "comparisons",
                     "final_mean", "final_low", "final_high", "broken_replicas"],
    "mean_series.csv": ["protocol", "integrator", "phi", "criterion", "t_star", "mean", "low", "high"],
}
OPTIONAL = {
    "replica_fits.csv": ["protocol", "integrator", "phi", "replica", "criterion", "valid", "k_d", "r_squared"],
    "phi_fits.csv": ["protocol", "integrator", "criterion", "points", "slope", "slope_stderr", "intercept",
                     "intercept_stderr", "r_squared"],
}
RUN_FILES = {
    "series.csv": ["t_star", "t_s", "cluster_fraction_bonds", "cluster_fraction_contacts", "bond_count",
                   "ke_agglomerate_over_surface", "com_z_over_d"],
    "events.csv": ["t_s", "t_star", "i", "j", "kind", "overlap_m", "normal_velocity_m_per_s"],
    "agglomerate.csv": ["t_star", "id", "x_m", "y_m", "z_m", "vx_m_per_s", "vy_m_per_s", "vz_m_per_s",
                        "ke_over_surface"],
}
CRITERIA = ("bonds", "contacts")
NAN = float("nan")


class InputError(Exception):
    pass


# --- small helpers -----------------------------------------------------------------------

def fnum(s):
    if s is None:
        return NAN
    s = str(s).strip()
    if s == "":
        return NAN
    try:
        return float(s)
    except ValueError:
        return NAN


def canon(phi):
    """A phi key that is the same whether the file printed %.7g or %.17g."""
    return float(f"{float(phi):.10g}")


def same(a, b):
    return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


def finite(x):
    return x is not None and isinstance(x, (float, int, np.floating, np.integer)) and math.isfinite(x)


def g(x, p=3):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.{p}g}"


def ci(x, lo, hi, p=3):
    if not finite(lo) or not finite(hi):
        return g(x, p)
    return f"{g(x, p)} [{g(lo, p)}, {g(hi, p)}]"


def w17(x):
    if x is None:
        return ""
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, str):
        return x
    if math.isnan(x):
        return "nan"
    return f"{x:.17g}"


def rng_for(*key):
    return np.random.default_rng(zlib.crc32("|".join(str(k) for k in key).encode()))


def boot_mean(x, *key):
    """Mean over replicas (axis 0) with its percentile bootstrap interval. x: (R,) or (R, T)."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[np.isfinite(x)]
    r = x.shape[0]
    if r == 0:
        shape = x.shape[1:]
        nan = np.full(shape, NAN) if shape else NAN
        return nan, nan, nan
    mean = x.mean(axis=0)
    if r < 2:  # one replica says nothing about the spread between replicas: no interval
        if x.ndim == 1:
            return float(mean), NAN, NAN
        return mean, np.full(mean.shape, NAN), np.full(mean.shape, NAN)
    weights = rng_for(*key).multinomial(r, np.full(r, 1.0 / r), size=BOOTSTRAP) / r
    means = weights @ x.reshape(r, -1)
    q = 100.0 * (1.0 - LEVEL) / 2.0
    lo, hi = np.percentile(means, [q, 100.0 - q], axis=0)
    if x.ndim == 1:
        return float(mean), float(lo[0]), float(hi[0])
    return mean, lo.reshape(x.shape[1:]), hi.reshape(x.shape[1:])


def boot_ratio_percent(a, b, statistic, *key):
    """Bias of statistic(b) against statistic(a) in % ((b - a)/a), with a bootstrap interval that
    resamples the replicas of a and b independently. a, b: arrays with replicas on axis 0."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    sa, sb = statistic(a), statistic(b)
    point = 100.0 * (sb - sa) / sa if finite(sa) and sa != 0 else NAN
    if len(a) < 2 or len(b) < 2 or not finite(point):
        return point, NAN, NAN
    rng = rng_for(*key)
    vals = []
    for _ in range(BOOTSTRAP):
        xa = a[rng.integers(0, len(a), len(a))]
        xb = b[rng.integers(0, len(b), len(b))]
        va, vb = statistic(xa), statistic(xb)
        if finite(va) and finite(vb) and va != 0:
            vals.append(100.0 * (vb - va) / va)
    if len(vals) < BOOTSTRAP // 2:
        return point, NAN, NAN
    q = 100.0 * (1.0 - LEVEL) / 2.0
    lo, hi = np.percentile(vals, [q, 100.0 - q])
    return point, float(lo), float(hi)


def clopper_pearson(k, n):
    if n <= 0:
        return NAN, NAN
    a = 1.0 - LEVEL
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def first_order_fit(t, y, fit_from, n0):
    """The study's model (dem/analysis/breakage_rate.hpp): ln y = c - k t* from t* = fit_from until
    the first sample with y <= 1/N0 (included). Returns (k_d, c) or (nan, nan) with < 3 points."""
    xs, ys = [], []
    for ti, yi in zip(t, y):
        if ti < fit_from * (1 - 1e-9) or not (yi > 0):
            continue
        xs.append(ti)
        ys.append(math.log(yi))
        if yi <= (1 + BROKEN_TOL) / n0:
            break
    if len(xs) < 3:
        return NAN, NAN
    if max(ys) - min(ys) == 0.0:
        return 0.0, ys[0]
    slope, c = np.polyfit(xs, ys, 1)
    return float(-slope), float(c)


def pooled_first_order(t, y, fit_from, n0):
    """The study's pooled fit (dem/analysis/breakage_ensemble.hpp): the first-order model on the
    replica-mean curve of y (replicas x samples), its window ending at the first sample at or
    after fit_from where the replicas at N = 1 carry more than MEAN_FLOOR_SHARE of the mean."""
    y = np.asarray(y, float)
    floor = (1 + BROKEN_TOL) / n0
    mean = y.mean(axis=0)
    share = np.where(y <= floor, y, 0.0).mean(axis=0) / mean
    end = len(t)
    for i in range(len(t)):
        if t[i] < fit_from * (1 - 1e-9):
            continue
        if share[i] > MEAN_FLOOR_SHARE:
            end = i + 1
            break
    return first_order_fit(t[:end], mean[:end], fit_from, float("inf"))[0]


def lower_or_value(x, lo):
    """The lower bound of an interval, or the value itself when there is none (one replica)."""
    return lo if finite(lo) else x


def read_study(path):
    """study.csv as key -> value. Read line by line: a value runs to the end of its line (the
    command line may hold quotes and commas), surrounding double quotes removed."""
    with open(path) as f:
        lines = f.read().splitlines()
    if not lines or lines[0].strip() != "key,value":
        raise InputError(f"{path}: the first line is not 'key,value'")
    out = {}
    for line in lines[1:]:
        if not line.strip():
            continue
        key, _, value = line.partition(",")
        value = value.strip()
        if len(value) >= 2 and value[0] == value[-1] == '"':
            value = value[1:-1].replace('""', '"')
        out[key.strip()] = value
    return out


def read_csv(path, columns):
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        header = reader.fieldnames or []
    missing = [c for c in columns if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
    return rows


def load_table(path, columns):
    with open(path) as f:
        header = f.readline().strip().split(",")
    missing = [c for c in columns if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except ValueError as e:
            raise InputError(f"{path}: not a numeric table ({e})")
    if data.size == 0:
        data = np.zeros((0, len(header)))
    return {name: data[:, k] for k, name in enumerate(header)}


def slug(s):
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in s)


# --- reading the study ---------------------------------------------------------------------

def load_index(out):
    if not os.path.isdir(out):
        raise InputError(f"{out}: no such folder (the output folder of `dem study breakage`)")
    missing = [n for n in ["study.csv", *REQUIRED] if not os.path.isfile(os.path.join(out, n))]
    if missing:
        raise InputError(f"{out} lacks {', '.join(missing)}: not a complete `dem study breakage` output folder")
    tables = {n: read_csv(os.path.join(out, n), cols) for n, cols in REQUIRED.items()}
    for n, cols in OPTIONAL.items():
        p = os.path.join(out, n)
        tables[n] = read_csv(p, cols) if os.path.isfile(p) else None
    study = read_study(os.path.join(out, "study.csv"))
    for key in ("d_m", "period_s", "n0"):
        if not finite(fnum(study.get(key))):
            raise InputError(f"{out}/study.csv: no numeric value for '{key}'")
    runs = tables["runs.csv"]
    if not runs:
        raise InputError(f"{out}/runs.csv lists no run")
    lacking = []
    for r in runs:
        for n in RUN_FILES:
            p = os.path.join(out, "runs", r["run_id"], n)
            if not os.path.isfile(p):
                lacking.append(p)
    if lacking:
        more = f" (and {len(lacking) - 5} more)" if len(lacking) > 5 else ""
        raise InputError(f"{out} lacks the run files {', '.join(lacking[:5])}{more}")
    for r in runs:
        r["phi_key"] = canon(fnum(r["phi"]))
        r["replica_n"] = int(fnum(r["replica"]))
    return study, runs, tables


class Run:
    """What the report needs of one run; the per-particle table is reduced here and dropped."""

    def __init__(self, out, row, d, frames_wanted):
        self.row = row
        self.protocol, self.integrator = row["protocol"], row["integrator"]
        self.phi, self.replica = row["phi_key"], row["replica_n"]
        self.n0 = int(fnum(row["n0"]))
        base = os.path.join(out, "runs", row["run_id"])
        s = load_table(os.path.join(base, "series.csv"), RUN_FILES["series.csv"])
        if len(s["t_star"]) == 0:
            raise InputError(f"{base}/series.csv has no sample")
        self.t = s["t_star"]
        self.bonds = s["cluster_fraction_bonds"]
        self.contacts = s["cluster_fraction_contacts"]
        self.ke = s["ke_agglomerate_over_surface"]
        self.com = s["com_z_over_d"]
        periods = fnum(row["periods"])
        self.end = periods if finite(periods) else float(self.t[-1])
        self.events = []
        for e in read_csv(os.path.join(base, "events.csv"), RUN_FILES["events.csv"]):
            self.events.append((fnum(e["t_s"]), fnum(e["t_star"]), int(e["i"]), int(e["j"]), e["kind"].strip(),
                                fnum(e["normal_velocity_m_per_s"])))
        self.events.sort(key=lambda e: e[0])  # stable: ties keep the file's order
        a = load_table(os.path.join(base, "agglomerate.csv"), RUN_FILES["agglomerate.csv"])
        self._reduce_agglomerate(a, d, frames_wanted)
        self._bonds(d)

    def _reduce_agglomerate(self, a, d, frames_wanted):
        if len(a["t_star"]) == 0:
            raise InputError(f"run {self.row['run_id']}: agglomerate.csv has no row")
        ts, si = np.unique(a["t_star"], return_inverse=True)
        ids, pi = np.unique(a["id"].astype(np.int64), return_inverse=True)
        shape = (len(ts), len(ids))
        z = np.full(shape, NAN)
        ke = np.full(shape, NAN)
        z[si, pi] = a["z_m"]
        ke[si, pi] = a["ke_over_surface"]
        self.sample_t = ts
        self.ids = ids
        self.id_index = {int(p): k for k, p in enumerate(ids)}
        self.z = z
        self.agg_com_z = np.nanmean(z, axis=1)
        # Initial height of every particle above the agglomerate's centre of mass, in d.
        self.h0 = (z[0] - self.agg_com_z[0]) / d
        # Onset sample: the first where the mean KE / (pi d^2 gamma) exceeds KE_ONSET.
        mean_ke = np.nanmean(ke, axis=1)
        above = np.nonzero(mean_ke > KE_ONSET)[0]
        self.onset = None
        if len(above):
            k = int(above[0])
            # Resolved: some sample after t = 0 was still below the onset (else the energy arrived
            # within the first sampling interval and its order of arrival is not seen).
            self.onset = (float(ts[k]), ke[k].copy(), k >= 2 or (k == 1 and ts[0] > 0))
        self.max_particle_ke = float(np.nanmax(ke))
        # Agglomerate height relative to the bed's centre of mass, in d, and its largest change.
        bed = np.interp(ts, self.t, self.com)
        rel = self.agg_com_z / d - bed
        self.rel_height_change = float(np.nanmax(np.abs(rel - rel[0])))
        self.frames = []
        if frames_wanted:
            x = np.full(shape, NAN)
            y = np.full(shape, NAN)
            x[si, pi] = a["x_m"]
            y[si, pi] = a["y_m"]
            for k in self._frame_samples(ts):
                self.frames.append((float(ts[k]), x[k] / d, y[k] / d, z[k] / d, ke[k].copy()))

    def _frame_samples(self, ts):
        """t* = 0, the first samples where the bonded cluster falls a quarter, half and three
        quarters of the way to its final size, and complete break-up (or the last sample)."""
        f = np.interp(ts, self.t, self.bonds)
        broken = np.nonzero(f <= (1 + BROKEN_TOL) / self.n0)[0]
        last = int(broken[0]) if len(broken) else len(ts) - 1
        fmin = float(f[last])
        picks = [0]
        for q in (0.25, 0.5, 0.75):
            level = 1.0 - (1.0 - fmin) * q
            hit = np.nonzero(f[: last + 1] <= level + 1e-12)[0]
            if len(hit):
                picks.append(int(hit[0]))
        picks.append(last)
        picks = sorted(set(picks))
        while len(picks) < 5:  # fill the widest gap when the drops coincide
            gaps = [(picks[k + 1] - picks[k], k) for k in range(len(picks) - 1)]
            if not gaps:
                break
            width, k = max(gaps)
            if width < 2:
                break
            picks.insert(k + 1, picks[k] + width // 2)
        return picks

    def _bonds(self, d):
        pairs = {}
        for t_s, t_star, i, j, kind, vn in self.events:
            if i > j:
                i, j = j, i
            pairs.setdefault((i, j), []).append((t_s, t_star, kind, vn))
        self.bond_rows = []
        for (i, j), evs in sorted(pairs.items()):
            formed = [e for e in evs if e[2] == "formed"]
            ruptured = [e for e in evs if e[2] == "ruptured"]
            initial = bool(formed) and formed[0][0] <= 0.0
            t_form = formed[0][1] if formed else NAN
            first = next((e for e in ruptured if not (e[0] < (formed[0][0] if formed else -1.0))), None)
            t_rup = first[1] if first else NAN
            vn = first[3] if first else NAN
            lifetime = (t_rup if first else self.end) - t_form
            height = NAN
            if formed and i in self.id_index and j in self.id_index:
                k = int(np.searchsorted(self.sample_t, t_form - 1e-12 * max(1.0, abs(t_form)), side="left"))
                if k < len(self.sample_t):
                    mid = 0.5 * (self.z[k, self.id_index[i]] + self.z[k, self.id_index[j]])
                    height = (mid - self.agg_com_z[k]) / d
            self.bond_rows.append(dict(i=i, j=j, initial=initial, formed=t_form, first_rupture=t_rup,
                                       lifetime=lifetime, vn=vn, ruptures=len(ruptured),
                                       reformations=max(0, len(formed) - 1), height=height))
        init = [b for b in self.bond_rows if b["initial"]]
        self.initial_count = len(init)
        self.initial_ruptures = np.array([b["first_rupture"] if finite(b["first_rupture"]) else np.inf
                                          for b in init])
        self.initial_heights = np.array([b["height"] for b in init])
        self.rupture_times = np.array([e[1] for e in self.events if e[4] == "ruptured"])
        self.formation_times = np.array([e[1] for e in self.events if e[4] == "formed" and e[0] > 0.0])
        self.ruptures_per_bond = (np.mean([b["ruptures"] for b in self.bond_rows]) if self.bond_rows else NAN)
        self.reformations_per_bond = (np.mean([b["reformations"] for b in self.bond_rows])
                                      if self.bond_rows else NAN)
        self.new_pairs = sum(1 for b in self.bond_rows if not b["initial"])
        # The order of the bond events (pairs and kinds, not times): do replicas differ at all?
        self.signature = hash(tuple((min(e[2], e[3]), max(e[2], e[3]), e[4]) for e in self.events))

    def survival(self, grid):
        if self.initial_count == 0:
            return np.full(len(grid), NAN)
        return np.array([(self.initial_ruptures > t).sum() for t in grid]) / self.initial_count


def on_grid(runs, attr, grid):
    return np.array([np.interp(grid, r.t, getattr(r, attr)) for r in runs])


def common_grid(runs):
    return max((r.t for r in runs), key=len)


# --- the analysis -----------------------------------------------------------------------

class Report:
    def __init__(self, out, docs):
        self.out, self.docs = out, docs
        self.written = []
        self.skipped = []  # (figure, reason)
        self.study, rows, self.tables = load_index(out)
        st = self.study
        self.d = fnum(st["d_m"])
        self.n0 = int(fnum(st["n0"]))
        self.period = fnum(st["period_s"])
        self.fit_from = fnum(st.get("fit_from_t_star"))
        if not finite(self.fit_from):
            self.fit_from = 0.02
        self.main = st.get("integrator", "").strip() or rows[0]["integrator"]
        self.compare = st.get("compare_integrator", "").strip()
        listed = [p for p in st.get("protocols", "").split(";") if p.strip()]
        present = []
        for r in rows:
            if r["protocol"] not in present:
                present.append(r["protocol"])
        self.protocols = [p for p in listed if p in present] + [p for p in present if p not in listed]
        # The runs of phi = 10 whose snapshots Fig. 3 shows: the lowest replica per protocol.
        fig3 = {}
        for r in rows:
            if r["integrator"] == self.main and same(r["phi_key"], 10.0):
                if r["protocol"] not in fig3 or r["replica_n"] < fig3[r["protocol"]]["replica_n"]:
                    fig3[r["protocol"]] = r
        fig3_ids = {r["run_id"] for r in fig3.values()}
        self.runs = []
        tty = sys.stderr.isatty()
        for k, r in enumerate(rows):
            if tty:
                print(f"\rreading run {k + 1} of {len(rows)}", end="", file=sys.stderr, flush=True)
            self.runs.append(Run(out, r, self.d, r["run_id"] in fig3_ids))
        if tty:
            print("\r\033[K", end="", file=sys.stderr, flush=True)
        self.groups = {}
        for run in self.runs:
            self.groups.setdefault((run.protocol, run.integrator, run.phi), []).append(run)
        for v in self.groups.values():
            v.sort(key=lambda r: r.replica)
        self.kinetics = {}
        for r in self.tables["kinetics.csv"]:
            self.kinetics[(r["protocol"], r["integrator"], canon(fnum(r["phi"])), r["criterion"])] = r
        self.mean_series = {}
        for r in self.tables["mean_series.csv"]:
            key = (r["protocol"], r["integrator"], canon(fnum(r["phi"])), r["criterion"])
            self.mean_series.setdefault(key, []).append((fnum(r["t_star"]), fnum(r["mean"]), fnum(r["low"]),
                                                         fnum(r["high"])))
        for key, v in self.mean_series.items():
            v.sort()
            self.mean_series[key] = np.array(v)
        self.phi_fits = {}
        for r in self.tables["phi_fits.csv"] or []:
            self.phi_fits[(r["protocol"], r["integrator"], r["criterion"])] = r

    def phis(self, protocol, integrator=None):
        integrator = integrator or self.main
        return sorted({k[2] for k in self.groups if k[0] == protocol and k[1] == integrator})

    def group(self, protocol, phi, integrator=None):
        integrator = integrator or self.main
        for k, v in self.groups.items():
            if k[0] == protocol and k[1] == integrator and same(k[2], phi):
                return v
        return None

    def kin(self, protocol, phi, criterion, integrator=None):
        integrator = integrator or self.main
        for k, v in self.kinetics.items():
            if k[0] == protocol and k[1] == integrator and same(k[2], phi) and k[3] == criterion:
                return v
        return None

    def mseries(self, protocol, phi, criterion, integrator=None):
        integrator = integrator or self.main
        for k, v in self.mean_series.items():
            if k[0] == protocol and k[1] == integrator and same(k[2], phi) and k[3] == criterion:
                return v
        return None

    def out_path(self, name):
        p = os.path.join(self.out, name)
        self.written.append(p)
        return p

    # ---- 1. per-bond statistics ----
    def bond_statistics(self):
        with open(self.out_path("bond_stats.csv"), "w") as f:
            f.write("protocol,integrator,phi,replica,i,j,initial,formed_t_star,first_rupture_t_star,lifetime_periods,"
                    "rupture_normal_velocity_m_per_s,ruptures,reformations,height_over_d\n")
            for run in self.runs:
                for b in run.bond_rows:
                    f.write(",".join([run.protocol, run.integrator, g(run.phi, 10), str(run.replica), str(b["i"]),
                                      str(b["j"]), "1" if b["initial"] else "0", w17(b["formed"]),
                                      w17(b["first_rupture"]) if finite(b["first_rupture"]) else "",
                                      w17(b["lifetime"]), w17(b["vn"]) if finite(b["vn"]) else "",
                                      str(b["ruptures"]), str(b["reformations"]), w17(b["height"])]) + "\n")
        self.survival = {}
        with open(self.out_path("bond_survival.csv"), "w") as f:
            f.write("protocol,integrator,phi,t_star,surviving_fraction,low,high\n")
            for key, runs in sorted(self.groups.items()):
                grid = common_grid(runs)
                surv = np.array([r.survival(grid) for r in runs])
                mean, lo, hi = boot_mean(surv, "survival", *key)
                self.survival[key] = (grid, mean, lo, hi, surv)
                for t, m, a, b in zip(grid, mean, lo, hi):
                    f.write(f"{key[0]},{key[1]},{g(key[2], 10)},{w17(t)},{w17(m)},{w17(a)},{w17(b)}\n")
        self.rates = {}
        sample = fnum(self.study.get("sample_t_star"))
        with open(self.out_path("event_rates.csv"), "w") as f:
            f.write("protocol,integrator,phi,t_star_bin_start,ruptures_per_period,formations_per_period\n")
            for key, runs in sorted(self.groups.items()):
                end = max(r.end for r in runs)
                width = max(end / 50.0, sample if finite(sample) else 0.0)
                nbins = max(1, int(math.ceil(end / width - 1e-9)))
                edges = np.arange(nbins + 1) * width
                rup = np.array([np.histogram(np.clip(r.rupture_times, 0, edges[-1]), edges)[0] for r in runs]) / width
                form = np.array([np.histogram(np.clip(r.formation_times, 0, edges[-1]), edges)[0]
                                 for r in runs]) / width
                self.rates[key] = (edges, rup.mean(axis=0), form.mean(axis=0), width)
                for k in range(nbins):
                    f.write(f"{key[0]},{key[1]},{g(key[2], 10)},{w17(edges[k])},{w17(rup.mean(axis=0)[k])},"
                            f"{w17(form.mean(axis=0)[k])}\n")

    # ---- 2. bottom first ----
    def bottom_first(self):
        self.bottom = {}
        cols = ["protocol", "integrator", "phi", "replicas", "lower_bonds", "upper_bonds", "middle_bonds",
                "lower_ruptured", "upper_ruptured", "lower_median_first_rupture_t_star",
                "upper_median_first_rupture_t_star", "rupture_u", "rupture_p_lower_first", "rupture_p_two_sided",
                "onset_t_star", "onset_replicas", "lower_particles", "upper_particles", "lower_mean_ke_over_surface",
                "upper_mean_ke_over_surface", "ke_difference", "ke_difference_low", "ke_difference_high",
                "replicas_lower_higher", "ke_u", "ke_p_lower_higher", "rupture_lower_first", "ke_lower_higher",
                "onset_at_first_sample"]
        with open(self.out_path("bottom_first.csv"), "w") as f:
            f.write(",".join(cols) + "\n")
            for key, runs in sorted(self.groups.items()):
                hs = np.concatenate([r.initial_heights for r in runs]) if runs else np.array([])
                tr = np.concatenate([r.initial_ruptures for r in runs]) if runs else np.array([])
                lower, upper = tr[hs < -MIDDLE_TOL_D], tr[hs > MIDDLE_TOL_D]
                middle = int(np.sum(np.abs(hs) <= MIDDLE_TOL_D))
                res = dict(replicas=len(runs), lower_bonds=len(lower), upper_bonds=len(upper), middle_bonds=middle,
                           lower_ruptured=int(np.isfinite(lower).sum()), upper_ruptured=int(np.isfinite(upper).sum()),
                           lower_median=float(np.median(lower)) if len(lower) else NAN,
                           upper_median=float(np.median(upper)) if len(upper) else NAN,
                           u=NAN, p_less=NAN, p_two=NAN)
                if len(lower) and len(upper) and (np.isfinite(lower).any() or np.isfinite(upper).any()):
                    # Never ruptured = after every rupture: one common value above the run's end.
                    big = 2.0 * max(r.end for r in runs) + 1.0
                    lo_, up_ = np.where(np.isfinite(lower), lower, big), np.where(np.isfinite(upper), upper, big)
                    res["u"], res["p_less"] = stats.mannwhitneyu(lo_, up_, alternative="less")
                    res["p_two"] = stats.mannwhitneyu(lo_, up_, alternative="two-sided")[1]
                res["rupture_ok"] = (finite(res["p_less"]) and res["p_less"] < P_VALUE
                                     and res["lower_median"] < res["upper_median"])
                # (b) KE of the lower against the upper half at the onset sample of each replica.
                lower_ke, upper_ke, diffs, t_on, higher, unresolved = [], [], [], [], 0, 0
                for r in runs:
                    if r.onset is None:
                        continue
                    t, ke, resolved = r.onset
                    unresolved += int(not resolved)
                    lk, uk = ke[r.h0 < -MIDDLE_TOL_D], ke[r.h0 > MIDDLE_TOL_D]
                    if not len(lk) or not len(uk):
                        continue
                    t_on.append(t)
                    lower_ke.extend(lk)
                    upper_ke.extend(uk)
                    diffs.append(float(np.mean(lk) - np.mean(uk)))
                    higher += int(np.mean(lk) > np.mean(uk))
                res.update(onset_t=float(np.mean(t_on)) if t_on else NAN, onset_replicas=len(t_on),
                           lower_particles=len(lower_ke), upper_particles=len(upper_ke),
                           lower_ke=float(np.mean(lower_ke)) if lower_ke else NAN,
                           upper_ke=float(np.mean(upper_ke)) if upper_ke else NAN, higher=higher, ke_u=NAN,
                           ke_p=NAN)
                res["diff"], res["diff_lo"], res["diff_hi"] = boot_mean(diffs, "ke_diff", *key)
                if lower_ke and upper_ke:
                    res["ke_u"], res["ke_p"] = stats.mannwhitneyu(lower_ke, upper_ke, alternative="greater")
                res["ke_ok"] = finite(res["ke_p"]) and res["ke_p"] < P_VALUE and res["lower_ke"] > res["upper_ke"]
                res["onset_unresolved"] = unresolved
                # More than half of the replicas reach the onset at their first sample: the order of
                # arrival is below the sampling resolution, so (b) is not a test.
                res["ke_resolved"] = bool(t_on) and unresolved * 2 <= len(t_on)
                self.bottom[key] = res
                vals = [key[0], key[1], g(key[2], 10), res["replicas"], res["lower_bonds"], res["upper_bonds"],
                        res["middle_bonds"], res["lower_ruptured"], res["upper_ruptured"], res["lower_median"],
                        res["upper_median"], res["u"], res["p_less"], res["p_two"], res["onset_t"],
                        res["onset_replicas"], res["lower_particles"], res["upper_particles"], res["lower_ke"],
                        res["upper_ke"], res["diff"], res["diff_lo"], res["diff_hi"], res["higher"], res["ke_u"],
                        res["ke_p"], int(res["rupture_ok"]), int(res["ke_ok"]), res["onset_unresolved"]]
                f.write(",".join(w17(float(v)) if isinstance(v, (float, np.floating)) else w17(v)
                                 for v in vals) + "\n")

    # ---- 3. integrator comparison ----
    def integrator_comparison(self):
        self.comparison = []
        if not self.compare:
            return
        want_phi = fnum(self.study.get("compare_phi"))
        want_protocol = self.study.get("compare_protocol", "").strip()
        pairs = []
        for (p, i, phi) in self.groups:
            if i != self.compare:
                continue
            if want_protocol and p != want_protocol:
                continue
            if finite(want_phi) and not same(phi, canon(want_phi)):
                continue
            if self.group(p, phi) is not None:
                pairs.append((p, phi))
        rows = []
        for p, phi in sorted(pairs):
            a, b = self.group(p, phi), self.group(p, phi, self.compare)
            res = dict(protocol=p, phi=phi, quantities=[])
            for crit in CRITERIA:
                ka, kb = self.kin(p, phi, crit), self.kin(p, phi, crit, self.compare)
                va = [fnum(ka[c]) if ka else NAN for c in ("pooled_k_d", "pooled_low", "pooled_high")]
                vb = [fnum(kb[c]) if kb else NAN for c in ("pooled_k_d", "pooled_low", "pooled_high")]
                attr = "bonds" if crit == "bonds" else "contacts"
                grid = common_grid(a + b)
                ya, yb = on_grid(a, attr, grid), on_grid(b, attr, grid)

                def pooled(y, grid=grid):
                    return pooled_first_order(grid, y, self.fit_from, self.n0)
                bias = boot_ratio_percent(ya, yb, pooled, "kd_bias", p, phi, crit)
                res["quantities"].append(self._quantity(f"pooled k_d by {crit} (per period)", va, vb, bias))
                fa = [fnum(ka[c]) if ka else NAN for c in ("final_mean", "final_low", "final_high")]
                fb = [fnum(kb[c]) if kb else NAN for c in ("final_mean", "final_low", "final_high")]
                last_a = np.array([getattr(r, attr)[-1] for r in a])
                last_b = np.array([getattr(r, attr)[-1] for r in b])
                bias = boot_ratio_percent(last_a, last_b, np.mean, "final_bias", p, phi, crit)
                res["quantities"].append(self._quantity(f"final N/N0 by {crit}", fa, fb, bias))
            ra = np.array([r.ruptures_per_bond for r in a])
            rb = np.array([r.ruptures_per_bond for r in b])
            va = boot_mean(ra, "rpb", p, phi, self.main)
            vb = boot_mean(rb, "rpb", p, phi, self.compare)
            bias = boot_ratio_percent(ra, rb, np.mean, "rpb_bias", p, phi)
            res["quantities"].append(self._quantity("ruptures per bond", va, vb, bias))
            # Both step functions evaluated exactly on one grid (interpolating a step between two
            # slightly different sample grids would invent differences).
            grid = common_grid(a + b)
            ma_, la_, ha_ = boot_mean(np.array([r.survival(grid) for r in a]), "survival", p, self.main, phi)
            mb_, lb_, hb_ = boot_mean(np.array([r.survival(grid) for r in b]), "survival", p, self.compare, phi)
            diff = np.abs(mb_ - ma_)
            k = int(np.argmax(diff))
            banded = np.isfinite(la_).all() and np.isfinite(lb_).all()
            overlap = (lb_ <= ha_ + 1e-12) & (la_ <= hb_ + 1e-12)
            res["quantities"].append(dict(name="survival of the initial bonds: largest absolute difference",
                                          main=(float(ma_[k]), float(la_[k]), float(ha_[k])),
                                          compare=(float(mb_[k]), float(lb_[k]), float(hb_[k])),
                                          overlap=bool(overlap.all()) if banded else None,
                                          bias=(100.0 * (mb_[k] - ma_[k]) / ma_[k] if ma_[k] else NAN, NAN, NAN),
                                          note=f"{g(float(diff[k]))} at t* = {g(grid[k])}"
                                               + (f"; bands overlap at {g(100 * overlap.mean())} % of the samples"
                                                  if banded else "; no bands (one replica)")))
            res["quantities"][-1]["agree"] = self._agree(res["quantities"][-1])
            verdicts = [q["agree"] for q in res["quantities"]]
            res["agree"] = False if False in verdicts else (None if None in verdicts else True)
            res["unjudged"] = [q for q in res["quantities"] if q["agree"] is None]
            rows.append(res)
        self.comparison = rows
        with open(self.out_path("integrator_comparison.csv"), "w") as f:
            f.write("protocol,phi,quantity,main_integrator,main_value,main_low,main_high,compare_integrator,"
                    "compare_value,compare_low,compare_high,cis_overlap,bias_percent,bias_low,bias_high,agree,note\n")
            for res in rows:
                for q in res["quantities"]:
                    f.write(",".join([res["protocol"], g(res["phi"], 10), f"\"{q['name']}\"", self.main,
                                      *(w17(float(v)) for v in q["main"]), self.compare,
                                      *(w17(float(v)) for v in q["compare"]),
                                      {True: "1", False: "0", None: ""}[q["overlap"]],
                                      *(w17(float(v)) for v in q["bias"]),
                                      {True: "1", False: "0", None: ""}[q["agree"]],
                                      f"\"{q.get('note', '')}\""]) + "\n")

    @staticmethod
    def _quantity(name, a, b, bias):
        a = tuple(float(v) for v in a)
        b = tuple(float(v) for v in b)
        if not all(finite(v) for v in (a[1], a[2], b[1], b[2])):
            overlap = None  # one replica on a side: no interval to judge by
        else:
            overlap = bool(a[1] <= b[2] + 1e-15 and b[1] <= a[2] + 1e-15)
        q = dict(name=name, main=a, compare=b, overlap=overlap, bias=bias)
        q["agree"] = Report._agree(q)
        return q

    @staticmethod
    def _agree(q):
        """True: the intervals overlap, or the values differ by at most EQUIVALENT_PERCENT; None: no
        interval and a larger difference; False otherwise."""
        if q["overlap"]:
            return True
        a, b, bias = q["main"][0], q["compare"][0], q["bias"][0]
        if (finite(bias) and abs(bias) <= EQUIVALENT_PERCENT) or (finite(a) and a == b):
            return True
        return None if q["overlap"] is None else False

    # ---- the claims ----
    def breakup_phis(self, protocol):
        return [phi for phi in self.phis(protocol) if phi >= BREAKUP_PHI - 1e-9]

    def claims(self, protocol):
        cells = []
        cells.append(self.claim1(protocol))
        cells.append(self.claim2(protocol))
        cells.append(self.claim3(protocol))
        cells.append(self.claim4(protocol))
        cells.append(self.claim5(protocol))
        cells.append(self.claim6(protocol))
        return cells

    @staticmethod
    def tally(oks):
        if not oks:
            return "not tested"
        if all(oks):
            return "holds"
        if not any(oks):
            return "does not hold"
        return "partly"

    def claim1(self, protocol):
        runs = self.group(protocol, 0.01)
        if runs is None:
            return ("phi = 0.01 not run", "not tested")
        kb, kc = self.kin(protocol, 0.01, "bonds"), self.kin(protocol, 0.01, "contacts")
        fb = [fnum(kb[c]) for c in ("final_mean", "final_low", "final_high")] if kb else [NAN] * 3
        fc = [fnum(kc[c]) for c in ("final_mean", "final_low", "final_high")] if kc else [NAN] * 3
        intact = finite(fb[0]) and lower_or_value(fb[0], fb[1]) > INTACT_LOW
        rel = boot_mean([r.rel_height_change for r in runs], "enbloc", protocol)
        en_bloc = finite(rel[0]) and (rel[2] if finite(rel[2]) else rel[0]) < EN_BLOC_D
        grid = common_grid(runs)
        com = on_grid(runs, "com", grid)
        mean, lo, hi = boot_mean(com, "com001", protocol)
        first = grid <= 1.0 + 1e-9
        kmin = int(np.argmin(mean[first]))
        drop = float(mean[0] - mean[first][kmin])
        collapse = drop >= COLLAPSE_D
        tail = grid >= grid[-1] - 1.0 + 1e-9 if grid[-1] - grid[0] > 1.0 else grid >= 0.5 * grid[-1]
        p2p = float(np.max(mean[tail]) - np.min(mean[tail]))
        self.claim1_facts = getattr(self, "claim1_facts", {})
        self.claim1_facts[protocol] = dict(com0=float(mean[0]), cmin=float(mean[first][kmin]),
                                           tmin=float(grid[first][kmin]), p2p=p2p)
        text = (f"final N/N0 by bonds {ci(*fb)}, by contacts {ci(*fc)}; agglomerate height relative to the bed's "
                f"COM changes by at most {ci(*rel)} d; bed COM {g(mean[0])} d at t* = 0, minimum "
                f"{g(mean[first][kmin])} d at t* = {g(grid[first][kmin])} (drop {g(drop)} d), peak-to-peak "
                f"{g(p2p)} d over the last {'period' if grid[-1] - grid[0] > 1.0 else 'half of the run'}")
        if not intact:
            verdict = "does not hold"
        elif en_bloc and collapse:
            verdict = "holds"
        else:
            verdict = "partly"
        why = []
        why.append("intact" if intact else "not intact")
        why.append("en bloc" if en_bloc else "not en bloc")
        why.append("bed collapses" if collapse else "no collapse of the bed")
        return (text + " (" + ", ".join(why) + ")", verdict)

    def claim2(self, protocol):
        parts, oks = [], []
        for phi in self.breakup_phis(protocol):
            kb, kc = self.kin(protocol, phi, "bonds"), self.kin(protocol, phi, "contacts")
            if kb is None:
                continue
            n, k = int(fnum(kb["replicas"])), int(fnum(kb["broken_replicas"]))
            lo, hi = clopper_pearson(k, n)
            kc_n = int(fnum(kc["broken_replicas"])) if kc else None
            runs = self.group(protocol, phi)
            at_end = sum(1 for r in runs if r.bonds[-1] <= (1 + BROKEN_TOL) / r.n0)
            parts.append(f"phi {g(phi)}: {k}/{n} reach N = 1 by bonds [{g(lo)}, {g(hi)}]"
                         + (f", {kc_n}/{n} by contacts" if kc else "") + f"; {at_end}/{len(runs)} at N = 1 at the end")
            oks.append(k == n if n else False)
        if not parts:
            return (f"no phi >= {g(BREAKUP_PHI)} run", "not tested")
        return ("; ".join(parts), self.tally(oks))

    def claim3(self, protocol):
        parts, oks = [], []
        for phi in self.breakup_phis(protocol):
            kb = self.kin(protocol, phi, "bonds")
            if kb is None:
                continue
            k, r2 = fnum(kb["pooled_k_d"]), fnum(kb["pooled_r_squared"])
            wins, comp = fnum(kb["first_order_wins"]), fnum(kb["comparisons"])
            pw = fnum(kb.get("pooled_first_order_wins", ""))
            pooled_says = {1.0: "yes", 0.0: "no"}.get(pw, "no comparison") if finite(pw) else None
            parts.append(f"phi {g(phi)}: pooled k_d {ci(k, fnum(kb['pooled_low']), fnum(kb['pooled_high']))}, "
                         f"R^2 {g(r2)}, first order beats the step model in {g(wins)}/{g(comp)} replicas"
                         + (f" (on the mean curve: {pooled_says})" if pooled_says else ""))
            oks.append(finite(k) and k > 0 and finite(r2) and r2 >= R2_FIRST_ORDER and finite(wins)
                       and finite(comp) and comp > 0 and wins > comp / 2)
        if not parts:
            return (f"no phi >= {g(BREAKUP_PHI)} run", "not tested")
        return ("; ".join(parts), self.tally(oks))

    def claim4(self, protocol):
        phis = self.phis(protocol)
        positive = [phi for phi in phis if (self.kin(protocol, phi, "bonds") is not None
                                            and fnum(self.kin(protocol, phi, "bonds")["pooled_k_d"]) > 0)]
        texts = []
        verdict = None
        for crit in CRITERIA:
            fit = self.phi_fits.get((protocol, self.main, crit))
            if fit is None:
                texts.append(f"by {crit}: no fit")
                continue
            s, se, r2, n = fnum(fit["slope"]), fnum(fit["slope_stderr"]), fnum(fit["r_squared"]), int(fnum(fit["points"]))
            lo = hi = NAN
            if n >= 3 and finite(se):
                tq = float(stats.t.ppf(0.5 + LEVEL / 2, n - 2))
                lo, hi = s - tq * se, s + tq * se
            texts.append(f"by {crit}: slope {g(s)} ± {g(se, 2)} (95 % CI [{g(lo)}, {g(hi)}]), R^2 {g(r2)}, "
                         f"{n} points")
            if crit == "bonds":
                if n < 3:
                    verdict = None
                else:
                    linear = finite(r2) and r2 >= R2_LINEAR and finite(lo) and lo > 0
                    if linear and lo <= 1.0 <= hi:
                        verdict = "holds"
                    elif linear:
                        verdict = "partly"
                    else:
                        verdict = "does not hold"
        texts.append(f"k_d > 0 by bonds at {len(positive)} of {len(phis)} phi")
        if verdict is None:
            if len(phis) < 3:
                verdict = "not tested"
            else:
                verdict = "does not hold"
        return ("; ".join(texts), verdict)

    def claim5(self, protocol):
        parts, oks = [], []
        lowest = None
        for phi in self.phis(protocol):
            runs = self.group(protocol, phi)
            mx = boot_mean([float(np.nanmax(r.ke)) for r in runs], "kemax", protocol, phi)
            if lowest is None and finite(mx[0]) and lower_or_value(mx[0], mx[1]) > 1.0:
                lowest = phi
            if phi < BREAKUP_PHI - 1e-9:
                continue
            pm = boot_mean([r.max_particle_ke for r in runs], "pkemax", protocol, phi)
            above = sum(1 for r in runs if r.max_particle_ke > 1.0)
            parts.append(f"phi {g(phi)}: max over t* of the mean KE/(4 pi d^2 gamma) {ci(*mx)}, max particle "
                         f"KE/(pi d^2 gamma) {ci(*pm)} (above 1 in {above}/{len(runs)} replicas)")
            mean_ok = finite(mx[0]) and lower_or_value(mx[0], mx[1]) > 1.0
            part_ok = above == len(runs)
            oks.append((mean_ok, part_ok))
        if not parts:
            return (f"no phi >= {g(BREAKUP_PHI)} run", "not tested")
        parts.append("lowest phi with the mean above 1 (CI): " + (g(lowest) if lowest is not None else "none"))
        if all(a and b for a, b in oks):
            v = "holds"
        elif not any(a or b for a, b in oks):
            v = "does not hold"
        else:
            v = "partly"
        return ("; ".join(parts), v)

    def claim6(self, protocol):
        parts, oks = [], []
        for phi in self.breakup_phis(protocol):
            b = self.bottom.get((protocol, self.main, phi))
            if b is None:
                continue
            ke_text = (f"onset t* {g(b['onset_t'])}: mean KE/(pi d^2 gamma) lower {g(b['lower_ke'])} vs upper "
                       f"{g(b['upper_ke'])} (p = {g(b['ke_p'], 2)})")
            if not b["ke_resolved"]:
                ke_text += (" - not resolved: the onset is the first sample after t = 0 in "
                            f"{b['onset_unresolved']}/{b['onset_replicas']} replicas")
            parts.append(f"phi {g(phi)}: median first rupture lower half {g(b['lower_median'])} vs upper "
                         f"{g(b['upper_median'])} (p = {g(b['p_less'], 2)}); {ke_text}")
            oks.append(b["rupture_ok"])
            oks.append(b["ke_ok"] if b["ke_resolved"] else None)
        if not parts:
            return (f"no phi >= {g(BREAKUP_PHI)} run", "not tested")
        if all(o is None for o in oks):
            v = "not tested"
        elif all(o is True for o in oks):
            v = "holds"
        elif not any(o is True for o in oks):
            v = "does not hold"
        else:
            v = "partly"
        return ("; ".join(parts), v)

    # ---- figures ----
    def fig_path(self, name):
        d = os.path.join(self.docs, "figures")
        os.makedirs(d, exist_ok=True)
        p = os.path.join(d, name)
        self.written.append(p)
        self.figures.append(name)
        return p

    def colors(self, n):
        return plt.cm.viridis(np.linspace(0.0, 0.9, max(n, 1)))

    def t_label(self):
        return f"t* = t / T (periods; T = {g(self.period * 1e3)} ms)"

    def figures_all(self):
        self.figures = []
        self.figure_notes = {}
        for protocol in self.protocols:
            phis = self.phis(protocol)
            if not phis:
                continue
            self.fig2(protocol, phis)
            self.fig_com(protocol, 0.01, "fig4", "Fig. 4")
            self.fig_com(protocol, 5.0, "fig5", "Fig. 5")
            self.fig6(protocol, phis)
            self.fig7(protocol, phis)
            self.fig3(protocol)
            self.fig_survival(protocol, phis)
            self.fig_rates(protocol, phis)
            self.fig_bottom(protocol, phis)
        self.fig_integrators()

    def fig2(self, protocol, phis):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for phi, c in zip(phis, self.colors(len(phis))):
            runs = self.group(protocol, phi)
            grid = common_grid(runs)
            mean, lo, hi = boot_mean(on_grid(runs, "ke", grid), "fig2", protocol, phi)
            ax.plot(grid, mean, color=c, label=f"phi = {g(phi)} ({len(runs)} replicas)")
            ax.fill_between(grid, lo, hi, color=c, alpha=0.2, lw=0)
        ax.axhline(1.0, color="grey", ls=":", lw=0.8)
        ax.set(xlabel=self.t_label(), ylabel="mean KE of agglomerate particles / (4 pi d^2 gamma)",
               title=f"{protocol}: agglomerate kinetic energy (paper Fig. 2); band: 95 % CI", yscale="log")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(f"fig2_{slug(protocol)}.png"), dpi=110)
        plt.close(fig)

    def fig_com(self, protocol, phi, stem, paper):
        runs = self.group(protocol, phi)
        name = f"{stem}_{slug(protocol)}.png"
        if runs is None:
            self.skipped.append((name, f"phi = {g(phi)} was not run for {protocol}"))
            return
        fig, (a, b) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        grid = common_grid(runs)
        mean, lo, hi = boot_mean(on_grid(runs, "com", grid), stem, protocol)
        a.plot(grid, mean, color="k", label=f"replica mean ({len(runs)} replicas)")
        a.fill_between(grid, lo, hi, color="k", alpha=0.2, lw=0, label="95 % CI")
        a.set(ylabel="bed centre of mass z / d", title=f"{protocol}, phi = {g(phi)} (paper {paper})")
        a.legend(fontsize=7)
        for crit, c in zip(CRITERIA, ("C0", "C1")):
            ms = self.mseries(protocol, phi, crit)
            if ms is None:
                continue
            b.plot(ms[:, 0], ms[:, 1], color=c, label=f"N/N0 by {crit}")
            b.fill_between(ms[:, 0], ms[:, 2], ms[:, 3], color=c, alpha=0.2, lw=0)
        b.set(xlabel=self.t_label(), ylabel="largest cluster N / N0", ylim=(0, 1.05))
        b.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(name), dpi=110)
        plt.close(fig)

    def pooled_line(self, protocol, phi, crit, integrator=None):
        k = self.kin(protocol, phi, crit, integrator)
        ms = self.mseries(protocol, phi, crit, integrator)
        if k is None or ms is None:
            return None
        kd, t0, t1 = fnum(k["pooled_k_d"]), fnum(k["pooled_t_first"]), fnum(k["pooled_t_last"])
        if not (finite(kd) and finite(t0) and finite(t1)):
            return None
        sel = (ms[:, 0] >= t0 - 1e-9) & (ms[:, 0] <= t1 + 1e-9) & (ms[:, 1] > 0)
        if not sel.any():
            return None
        # The least-squares intercept for the fitted slope: mean of ln y + k t over the window.
        c = float(np.mean(np.log(ms[sel, 1]) + kd * ms[sel, 0]))
        ts = np.array([t0, t1])
        return ts, np.exp(c - kd * ts), kd

    def fig6(self, protocol, phis):
        name = f"fig6_{slug(protocol)}.png"
        has17 = self.group(protocol, 17.0) is not None
        if not has17:
            self.figure_notes[name] = "phi = 17 not run: only the panel with every phi"
        fig, axes = plt.subplots(1, 2 if has17 else 1, figsize=(13 if has17 else 7, 4.5), squeeze=False)
        axes = axes[0]
        if has17:
            a = axes[0]
            for crit, c in zip(CRITERIA, ("C0", "C1")):
                ms = self.mseries(protocol, 17.0, crit)
                if ms is None:
                    continue
                a.plot(ms[:, 0], ms[:, 1], color=c, label=f"N/N0 by {crit}")
                a.fill_between(ms[:, 0], ms[:, 2], ms[:, 3], color=c, alpha=0.2, lw=0)
                line = self.pooled_line(protocol, 17.0, crit)
                if line:
                    a.plot(line[0], line[1], color=c, ls="--", lw=1.5,
                           label=f"first-order fit by {crit}: k_d = {g(line[2])} per period")
            a.axvline(self.fit_from, color="grey", ls=":", lw=0.8)
            a.set(xlabel=self.t_label(), ylabel="N / N0", yscale="log",
                  title=f"{protocol}, phi = 17 (paper Fig. 6); band: 95 % CI")
            a.legend(fontsize=7)
        b = axes[-1]
        for phi, c in zip(phis, self.colors(len(phis))):
            for crit, ls in zip(CRITERIA, ("-", "--")):
                ms = self.mseries(protocol, phi, crit)
                if ms is None:
                    continue
                b.plot(ms[:, 0], ms[:, 1], color=c, ls=ls, lw=1.0,
                       label=f"phi = {g(phi)}" if crit == "bonds" else None)
            line = self.pooled_line(protocol, phi, "bonds")
            if line:
                b.plot(line[0], line[1], color="k", ls=":", lw=1.0)
        b.axvline(self.fit_from, color="grey", ls=":", lw=0.8)
        b.set(xlabel=self.t_label(), ylabel="N / N0", yscale="log",
              title="every phi: by bonds (solid), by contacts (dashed), fits by bonds (dotted)")
        b.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(name), dpi=110)
        plt.close(fig)

    def fig7(self, protocol, phis):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        zero = {}
        any_positive = False
        for crit, c, m in zip(CRITERIA, ("C0", "C1"), ("o", "s")):
            pts = []
            for phi in phis:
                k = self.kin(protocol, phi, crit)
                if k is None:
                    continue
                kd, lo, hi = fnum(k["pooled_k_d"]), fnum(k["pooled_low"]), fnum(k["pooled_high"])
                if finite(kd) and kd > 0:
                    pts.append((phi, kd, lo, hi))
                else:
                    zero.setdefault(crit, []).append(phi)
            if pts:
                any_positive = True
                x = np.array([p[0] for p in pts])
                y = np.array([p[1] for p in pts])
                lo = np.array([p[2] if finite(p[2]) else p[1] for p in pts])
                hi = np.array([p[3] if finite(p[3]) else p[1] for p in pts])
                ax.errorbar(x, y, yerr=[np.maximum(y - lo, 0), np.maximum(hi - y, 0)], color=c, marker=m, ls="none",
                            capsize=3, label=f"pooled k_d by {crit} (95 % CI)")
            fit = self.phi_fits.get((protocol, self.main, crit))
            if fit is not None and pts and finite(fnum(fit["slope"])):
                xs = np.linspace(min(p[0] for p in pts), max(p[0] for p in pts), 50)
                ax.plot(xs, np.exp(fnum(fit["intercept"]) + fnum(fit["slope"]) * xs), color=c, ls="--",
                        label=f"ln k_d = {g(fnum(fit['intercept']))} + {g(fnum(fit['slope']))} phi "
                              f"(R^2 {g(fnum(fit['r_squared']))})")
        note = "; ".join(f"k_d not positive by {c} at phi = {', '.join(g(p) for p in v)}" for c, v in zero.items())
        if any_positive:
            ax.set_yscale("log")
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no positive k_d: no first-order breakage in the fit window", ha="center",
                    va="center", transform=ax.transAxes)
        if note:
            ax.text(0.01, 0.01, note, transform=ax.transAxes, fontsize=7, va="bottom")
        ax.set(xlabel="phi = (2 pi A f)^2 / (pi d^2 gamma / m)", ylabel="k_d (per period)",
               title=f"{protocol}: rate constant against phi (paper Fig. 7)")
        fig.tight_layout()
        fig.savefig(self.fig_path(f"fig7_{slug(protocol)}.png"), dpi=110)
        plt.close(fig)

    def fig3(self, protocol):
        name = f"fig3_{slug(protocol)}.png"
        runs = self.group(protocol, 10.0)
        if runs is None:
            self.skipped.append((name, f"phi = 10 was not run for {protocol}"))
            return
        run = runs[0]
        frames = run.frames
        ke_all = np.concatenate([f[4] for f in frames])
        pos = ke_all[np.isfinite(ke_all) & (ke_all > 0)]
        vmax = float(pos.max()) if len(pos) else 1.0
        vmin = max(float(pos.min()) if len(pos) else vmax * 1e-6, vmax * 1e-6)
        if vmin >= vmax:
            vmin = vmax / 10
        norm = LogNorm(vmin=vmin, vmax=vmax)
        cmap = plt.get_cmap("jet").copy()
        cmap.set_under("lightgrey")  # below the scale (a particle at rest: KE = 0 is off a log scale)
        fig, axes = plt.subplots(1, len(frames), figsize=(3.0 * len(frames) + 1.5, 3.9), squeeze=False,
                                 layout="constrained")
        axes = axes[0]
        collection = None
        for ax, (t, x, y, z, ke) in zip(axes, frames):
            ok = np.isfinite(x) & np.isfinite(z)
            cx, cz = np.mean(x[ok]), np.mean(z[ok])
            order = np.argsort(y[ok])  # far particles first, near ones drawn over them
            xs, zs, ks = (x[ok] - cx)[order], (z[ok] - cz)[order], ke[ok][order]
            ks = np.where(ks >= vmin, ks, vmin * 1e-3)  # drawn in the "under" colour
            collection = PatchCollection([Circle((a, b), 0.5) for a, b in zip(xs, zs)], cmap=cmap, norm=norm,
                                         edgecolor="k", linewidth=0.3)
            collection.set_array(ks)
            ax.add_collection(collection)
            span = max(2.5, float(np.max(np.abs(np.concatenate([xs, zs])))) + 0.7)
            ax.set(xlim=(-span, span), ylim=(-span, span), aspect="equal", xlabel="(x - x_com) / d",
                   title=f"t* = {g(t)}\ncom z = {g(cz)} d")
        axes[0].set_ylabel("(z - z_com) / d   (wall below)")
        fig.colorbar(collection, ax=list(axes), label="particle KE / (pi d^2 gamma)\n(grey: below the scale)",
                     shrink=0.8, extend="min")
        fig.suptitle(f"{protocol}, phi = 10, replica {run.replica}: the agglomerate in the x-z plane "
                     f"(paper Fig. 3)", fontsize=9)
        fig.savefig(self.fig_path(name), dpi=110)
        plt.close(fig)
        self.figure_notes[name] = (f"replica {run.replica}, t* = " + ", ".join(g(f[0]) for f in frames)
                                   + f"; colour scale {g(vmin)} to {g(vmax)}, grey below it")

    def fig_survival(self, protocol, phis):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for phi, c in zip(phis, self.colors(len(phis))):
            grid, mean, lo, hi, _ = self.survival[(protocol, self.main, phi)]
            ax.step(grid, mean, where="post", color=c, label=f"phi = {g(phi)}")
            ax.fill_between(grid, lo, hi, step="post", color=c, alpha=0.2, lw=0)
        ax.axvline(self.fit_from, color="grey", ls=":", lw=0.8)
        ax.set(xlabel=self.t_label() + ", log scale", ylabel="fraction of the initial bonds not yet ruptured",
               title=f"{protocol}: survival of the initial bonds; band: 95 % CI", ylim=(0, 1.05), xscale="log")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(f"bond_survival_{slug(protocol)}.png"), dpi=110)
        plt.close(fig)

    def fig_rates(self, protocol, phis):
        fig, (a, b) = plt.subplots(1, 2, figsize=(13, 4.5))
        positive = False
        for phi, c in zip(phis, self.colors(len(phis))):
            edges, rup, form, width = self.rates[(protocol, self.main, phi)]
            a.stairs(rup, edges, color=c, label=f"phi = {g(phi)} (bins {g(width)})")
            b.stairs(form, edges, color=c, label=f"phi = {g(phi)}")
            positive = positive or (rup > 0).any() or (form > 0).any()
        for ax, what in ((a, "ruptures"), (b, "formations (after t = 0)")):
            ax.set(xlabel=self.t_label(), ylabel=f"{what.split()[0]} per period (replica mean)",
                   title=f"{protocol}: bond {what}")
            if positive:
                ax.set_yscale("symlog", linthresh=1.0)
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(f"event_rates_{slug(protocol)}.png"), dpi=110)
        plt.close(fig)

    def fig_bottom(self, protocol, phis):
        n = len(phis)
        cols = min(n, 4)
        rows = int(math.ceil(n / cols))
        fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.3 * rows), squeeze=False)
        for k, phi in enumerate(phis):
            ax = axes[k // cols][k % cols]
            runs = self.group(protocol, phi)
            h = np.concatenate([r.initial_heights for r in runs])
            t = np.concatenate([r.initial_ruptures for r in runs])
            end = max(r.end for r in runs)
            done = np.isfinite(t)
            ax.scatter(h[done], t[done], s=10, color="C3", alpha=0.6, label="first rupture")
            ax.scatter(h[~done], np.full((~done).sum(), end), s=14, marker="^", facecolors="none",
                       edgecolors="C0", label="never ruptured (drawn at the end)")
            b = self.bottom[(protocol, self.main, phi)]
            for med, lbl, side in ((b["lower_median"], "lower median", -1), (b["upper_median"], "upper median", 1)):
                if finite(med):
                    ax.plot([0, 2 * side], [med, med], color="k", lw=1.2)
            ax.axvline(0, color="grey", lw=0.6)
            if done.any():
                ax.set_yscale("log")
            ax.set(title=f"phi = {g(phi)}: p(lower first) = {g(b['p_less'], 2)}", xlabel="bond height at formation / d",
                   ylabel="first rupture t* (periods)")
            ax.legend(fontsize=6)
        for k in range(n, rows * cols):
            axes[k // cols][k % cols].axis("off")
        fig.suptitle(f"{protocol}: first rupture of the initial bonds against their height\nabove the "
                     "agglomerate's centre of mass (wall below; black: median per half)", fontsize=9)
        fig.tight_layout()
        fig.savefig(self.fig_path(f"bottom_first_{slug(protocol)}.png"), dpi=110)
        plt.close(fig)

    def fig_integrators(self):
        name = "fixed_vs_multirate.png"
        if not self.comparison:
            self.skipped.append((name, "the study ran no comparison integrator" if not self.compare else
                                 f"no runs of both {self.main} and {self.compare} at the same protocol and phi"))
            return
        res = self.comparison[0]
        p, phi = res["protocol"], res["phi"]
        fig, (a, b, c) = plt.subplots(1, 3, figsize=(16, 4.5))
        for integ, color in ((self.main, "C0"), (self.compare, "C3")):
            for crit, ls in zip(CRITERIA, ("-", "--")):
                ms = self.mseries(p, phi, crit, integ)
                if ms is None:
                    continue
                a.plot(ms[:, 0], ms[:, 1], color=color, ls=ls, label=f"{integ}, by {crit}")
                a.fill_between(ms[:, 0], ms[:, 2], ms[:, 3], color=color, alpha=0.15, lw=0)
            grid, mean, lo, hi, _ = self.survival[(p, integ, phi)]
            b.step(grid, mean, where="post", color=color, label=integ)
            b.fill_between(grid, lo, hi, step="post", color=color, alpha=0.2, lw=0)
        kd = [q for q in res["quantities"] if q["name"].startswith("pooled k_d")]
        for k, q in enumerate(kd):
            for off, integ, v, color in ((-0.1, self.main, q["main"], "C0"), (0.1, self.compare, q["compare"], "C3")):
                err = [[max(v[0] - v[1], 0) if finite(v[1]) else 0], [max(v[2] - v[0], 0) if finite(v[2]) else 0]]
                c.errorbar([k + off], [v[0]], yerr=err, color=color, marker="o", capsize=4,
                           label=integ if k == 0 else None)
        c.set_xticks(range(len(kd)), [q["name"].split(" by ")[1].split(" ")[0] for q in kd])
        a.set(xlabel=self.t_label(), ylabel="N / N0", yscale="log", title=f"{p}, phi = {g(phi)}: mean N/N0, 95 % CI")
        b.set(xlabel=self.t_label(), ylabel="fraction of initial bonds not yet ruptured", ylim=(0, 1.05),
              title="survival of the initial bonds")
        c.set(xlabel="criterion", ylabel="pooled k_d (per period)", title="k_d with 95 % CI")
        for ax in (a, b, c):
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(name), dpi=110)
        plt.close(fig)

    # ---- reproduction.md ----
    def markdown(self, out_arg, docs_arg):
        st = self.study
        L = []

        def sv(key):
            v = st.get(key, "")
            return g(fnum(v), 6) if finite(fnum(v)) else (v or "(not recorded)")
        wall = fnum(st.get("wall_seconds"))
        run_wall = sum(fnum(r.row["wall_s"]) for r in self.runs if finite(fnum(r.row["wall_s"])))
        L.append("# Reproduction of the paper's results\n")
        L.append(f"Generated by `tools/report_breakage.py {out_arg} {docs_arg}` from the output folder of "
                 "`dem study breakage`; do not edit by hand: rerun the command. Every number below is read from "
                 "or computed from that folder; only the paper's own statements are quoted as claims.\n")
        L.append("## What was run\n")
        L.append(f"- Command: `{st.get('command', '(not recorded)')}`")
        this_time = st.get("runs_this_time", "").strip()
        reused = (f" ({this_time} of the {st.get('runs', len(self.runs))} runs were run by it, the others reused "
                  "from an earlier invocation)") if this_time and this_time != st.get("runs", "") else ""
        L.append(f"- Wall time of the study command: {g(wall, 6)} s ({g(wall / 3600)} h) with {st.get('jobs', '?')} "
                 f"job(s){reused}; the runs' own wall times add up to {g(run_wall, 6)} s. Date: "
                 f"{st.get('date', '(not recorded)')}.")
        inv_path = os.path.join(self.out, "invocations.csv")
        if os.path.exists(inv_path):
            with open(inv_path, newline="") as f:
                inv = list(csv.DictReader(f))
            if len(inv) > 1:
                total = sum(fnum(r["wall_seconds"]) for r in inv)
                parts = "; ".join(f"{r['date_utc']}: {g(fnum(r['wall_seconds']), 6)} s, {r['runs_computed']} of "
                                  f"{r['runs_in_plan']} runs computed, {r['jobs']} job(s)" for r in inv)
                L.append(f"- The study was run in {len(inv)} invocations (invocations.csv), {g(total, 6)} s "
                         f"({g(total / 3600)} h) of wall time in all: {parts}.")
        reps = []
        for p in self.protocols:
            counts = sorted({len(self.group(p, phi)) for phi in self.phis(p)})
            if counts:
                reps.append(f"`{p}` {counts[0]}" + (f" to {counts[-1]}" if counts[-1] != counts[0] else ""))
        limit = sv("low_phi_limit") if st.get("low_phi_limit", "").strip() else "the study's low-phi limit"
        L.append(f"- {len(self.runs)} runs; replicas per phi: {', '.join(reps)} (the study's setting: "
                 f"{sv('replicas')}); phi values: {', '.join(g(p) for p in sorted({r.phi for r in self.runs}))}; "
                 f"{sv('periods_long')} periods at phi <= {limit}, {sv('periods_short')} above; sampled every "
                 f"{sv('sample_t_star')} periods; first-order fits from t* = {g(self.fit_from)} (the paper, section "
                 f"3.3: from t* = 0.02). N0 = {self.n0}, d = {g(self.d)} m, surface energy "
                 f"{sv('surface_energy_j_per_m2')} J/m^2, particle mass {sv('particle_mass_kg')} kg, "
                 f"T = {g(self.period)} s.")
        L.append(f"- Integrator: `{self.main}`: {INTEGRATOR_WHY.get(self.main, 'see docs/physics.md')}."
                 + (f" Comparison integrator: `{self.compare}` at protocol `{st.get('compare_protocol', '')}`, "
                    f"phi = {sv('compare_phi')} (section \"Fixed against multirate\")." if self.compare else ""))
        L.append("- Protocols (initial states):")
        for p in self.protocols:
            L.append(f"  - `{p}`: {protocol_meaning(p, st)}.")
        L.append("")
        L.append("N is the largest cluster of agglomerate particles, by JKR bonds (\"bonds\") and by geometric "
                 "contact r <= d (\"contacts\", the paper's criterion); docs/physics.md, \"Clusters\". Intervals "
                 f"are {g(100 * LEVEL)} % bootstrap intervals over replicas ({st.get('bootstrap_samples', '?')} "
                 f"resamples in the study's kinetics, {BOOTSTRAP} in this report's own statistics) unless said "
                 "otherwise; with few replicas they are rough, and with one replica there is none (the value alone is "
                 "given, and the verdict rules below compare the value itself).\n")
        # claims
        L.append("## The paper's claims against the results\n")
        L.append("Verdict rules (`holds` / `partly` / `does not hold`; `not tested` when the data is absent); "
                 f"claims 2, 3, 5 and 6 are judged at every phi >= {g(BREAKUP_PHI)} that was run: `holds` when the "
                 "condition is met at every such phi, `does not hold` when at none, `partly` otherwise.\n")
        L.append(f"1. Intact: the {g(100 * LEVEL)} % CI of the final mean N/N0 by bonds lies above {g(INTACT_LOW)}; en "
                 f"bloc: the agglomerate's height relative to the bed's centre of mass changes by less than "
                 f"{g(EN_BLOC_D)} d (upper CI of the replica mean of its largest change); collapse: the replica-mean "
                 f"bed COM falls at least {g(COLLAPSE_D)} d below its start within the first period. `holds`: all "
                 "three; `does not hold`: not intact; `partly`: intact only.")
        L.append("2. Every replica reaches N = 1 by bonds by the end of its run (Clopper-Pearson interval on the "
                 "fraction).")
        L.append(f"3. At each phi: pooled k_d > 0, pooled R^2 >= {g(R2_FIRST_ORDER)}, and the first-order model "
                 "beats the step-then-plateau model (AIC) in more than half of the replicas.")
        L.append(f"4. Over the phi values with a pooled k_d > 0 by bonds (phi_fits.csv; at least 3 needed): linear when "
                 f"R^2 >= {g(R2_LINEAR)} and the 95 % CI of the slope (t distribution) lies above 0; `holds` when "
                 "linear and the CI contains 1 (k_d ~ exp(phi)), `partly` when linear only, `does not hold` when "
                 "not linear or when 3 or more phi were run but fewer than 3 have k_d > 0; `not tested` when fewer "
                 "than 3 phi were run.")
        L.append("5. At each phi: the lower CI of the replica mean of max over t* of the agglomerate's mean "
                 "KE / (4 pi d^2 gamma) above 1, and in every replica some particle's KE / (pi d^2 gamma) above 1; "
                 "`partly` when only some of these hold.")
        L.append(f"6. At each phi, initial bonds below the agglomerate's centre of mass (height < -{g(MIDDLE_TOL_D)} d "
                 f"at t = 0) against those above (> {g(MIDDLE_TOL_D)} d): (a) their first ruptures come earlier "
                 f"(lower median, one-sided Mann-Whitney p < {g(P_VALUE)}, never-ruptured bonds ranked last); "
                 f"(b) at the onset sample (first sample where the mean KE / (pi d^2 gamma) exceeds {g(KE_ONSET)}) "
                 f"the lower-half particles (by their height at t = 0) carry more KE (one-sided Mann-Whitney "
                 f"p < {g(P_VALUE)}, particles pooled over replicas); (b) is not resolved, and left out, when the "
                 "onset is the first sample after t = 0 in more than half of the replicas (the energy arrived "
                 "within one sampling interval). `holds`: every test at every phi passes; `does not hold`: none "
                 "passes; `partly` otherwise.\n")
        claims = [
            "(1) phi = 0.01: the agglomerate stays intact and moves en bloc with the bed; the bed's COM drops by "
            "collapse, then oscillates (Fig. 4)",
            "(2) phi >= 5: the agglomerate completely disintegrates (conclusions; Fig. 5)",
            "(3) breakage is first order from t* = 0.02 until complete deagglomeration (section 3.3, Fig. 6)",
            "(4) ln k_d is linear in phi, k_d ~ exp(phi) (Fig. 7)",
            "(5) for phi >= 5 the agglomerate particles' KE exceeds the surface energy (Fig. 2)",
            "(6) particles at the bottom of the agglomerate gain energy first and break first (Fig. 3)",
        ]
        per_protocol = {p: self.claims(p) for p in self.protocols}
        self.verdicts = {p: [v for _, v in c] for p, c in per_protocol.items()}
        L.append("| the paper's claim | " + " | ".join(f"`{p}`" for p in self.protocols) + " |")
        L.append("| --- |" + " --- |" * len(self.protocols))
        for k, claim in enumerate(claims):
            cells = [f"{per_protocol[p][k][0]} → **{per_protocol[p][k][1]}**" for p in self.protocols]
            L.append(f"| {claim} | " + " | ".join(c.replace("|", "/") for c in cells) + " |")
        L.append("")
        # kinetics
        L.append("## Breakage kinetics\n")
        L.append(f"First-order fits ln(N/N0) = c - k_d t* from t* = {g(self.fit_from)} until complete break-up "
                 "(from kinetics.csv, written by the study). Pooled: the fit of the replica-mean N/N0, its window "
                 "ending where the replicas that reached N = 1 begin to dominate the mean "
                 "(dem/analysis/breakage_ensemble.hpp), its interval a bootstrap over replicas; mean: the mean of the replicas' own k_d; R^2: pooled (median over "
                 "replicas); wins: replicas where the first-order model beats the step-then-plateau model by AIC; "
                 "final: N/N0 at the end of the run; broken: replicas reaching N = 1. k_d is per period.\n")
        hdr = ["phi", "replicas"]
        for crit in CRITERIA:
            hdr += [f"{crit}: pooled k_d", "mean k_d", "R^2 (median)", "wins", "final N/N0", "broken"]
        max_dev = 0.0
        for p in self.protocols:
            L.append(f"### `{p}` ({self.main})\n")
            L.append("| " + " | ".join(hdr) + " |")
            L.append("|" + " --- |" * len(hdr))
            for phi in self.phis(p):
                cells = [g(phi), str(len(self.group(p, phi)))]
                for crit in CRITERIA:
                    k = self.kin(p, phi, crit)
                    if k is None:
                        cells += ["n/a"] * 6
                        continue
                    cells += [ci(fnum(k["pooled_k_d"]), fnum(k["pooled_low"]), fnum(k["pooled_high"])),
                              ci(fnum(k["mean_k_d"]), fnum(k["mean_low"]), fnum(k["mean_high"])),
                              f"{g(fnum(k['pooled_r_squared']))} ({g(fnum(k['median_r_squared']))})",
                              f"{k['first_order_wins']}/{k['comparisons']}",
                              ci(fnum(k["final_mean"]), fnum(k["final_low"]), fnum(k["final_high"])),
                              f"{k['broken_replicas']}/{k['replicas']}"]
                    runs = self.group(p, phi)
                    grid = common_grid(runs)
                    mine = pooled_first_order(grid, on_grid(runs, crit, grid), self.fit_from, self.n0)
                    theirs = fnum(k["pooled_k_d"])
                    if finite(mine) and finite(theirs):
                        max_dev = max(max_dev, abs(mine - theirs) / max(abs(theirs), 1e-300) if theirs else abs(mine))
                L.append("| " + " | ".join(cells) + " |")
            L.append("")
            for crit in CRITERIA:
                fit = self.phi_fits.get((p, self.main, crit))
                if fit is None:
                    L.append(f"- ln k_d against phi by {crit}: no fit (fewer than 2 phi with a positive pooled k_d).")
                else:
                    slope = fnum(fit["slope"])
                    L.append(f"- ln k_d against phi by {crit}: ln k_d = {g(fnum(fit['intercept']), 4)} "
                             f"(± {g(fnum(fit['intercept_stderr']), 2)}) {'-' if slope < 0 else '+'} "
                             f"{g(abs(slope), 4)} (± {g(fnum(fit['slope_stderr']), 2)}) phi, "
                             f"R^2 = {g(fnum(fit['r_squared']))}, {fit['points']} points.")
            L.append("")
        L.append(f"Cross-check: the pooled k_d recomputed here from the runs' series.csv (the same model) differs "
                 f"from kinetics.csv by at most {g(max_dev, 2)} (relative).\n")
        # per-bond
        L.append("## Per-bond statistics\n")
        L.append("From events.csv and agglomerate.csv of every run (OUT/bond_stats.csv, one row per bonded pair; "
                 "bond_survival.csv; event_rates.csv). Initial bonds: bonded at t = 0. Ruptured: share of the initial "
                 "bonds ruptured at least once by the end; survival: share never ruptured, at the end; ruptures and "
                 "re-formations per bond: over every pair ever bonded; new pairs: pairs first bonded after t = 0; "
                 f"before fit: share of the initial bonds' first ruptures before t* = {g(self.fit_from)}; v_n: "
                 "normal velocity at first rupture.\n")
        L.append("| protocol | phi | initial bonds per replica | ruptured | median first rupture t* | survival at end | "
                 "ruptures per bond | re-formations per bond | new pairs per replica | before fit | mean abs. v_n (m/s) |")
        L.append("|" + " --- |" * 11)
        self.causes = {}
        for p in self.protocols:
            for phi in self.phis(p):
                runs = self.group(p, phi)
                key = (p, self.main, phi)
                init = np.array([r.initial_count for r in runs])
                rup_share = [np.isfinite(r.initial_ruptures).mean() if r.initial_count else NAN for r in runs]
                allr = np.concatenate([r.initial_ruptures for r in runs])
                fin = allr[np.isfinite(allr)]
                before = (fin < self.fit_from).sum() / len(allr) if len(allr) else NAN
                surv = self.survival[key]
                vns = [b["vn"] for r in runs for b in r.bond_rows if b["initial"] and finite(b["vn"])]
                L.append(f"| `{p}` | {g(phi)} | {g(init.mean())} | "
                         f"{ci(*boot_mean(rup_share, 'rup', *key))} | {g(float(np.median(fin))) if len(fin) else 'none'} | "
                         f"{ci(surv[1][-1], surv[2][-1], surv[3][-1])} | "
                         f"{ci(*boot_mean([r.ruptures_per_bond for r in runs], 'rpb', p, phi, self.main))} | "
                         f"{ci(*boot_mean([r.reformations_per_bond for r in runs], 'ref', *key))} | "
                         f"{g(np.mean([r.new_pairs for r in runs]))} | {g(before)} | "
                         f"{g(float(np.mean(np.abs(vns)))) if vns else 'n/a'} |")
                self.causes[key] = dict(before=before)
        L.append("")
        L.append("Bottom first (bottom_first.csv; the claim-6 rule above): initial bonds in the lower and upper "
                 "halves of the agglomerate, pooled over replicas.\n")
        L.append("| protocol | phi | lower / upper / middle bonds | ruptured lower / upper | median first rupture lower | "
                 "upper | p (lower first) | onset t* | KE lower | KE upper | lower - upper (replica mean) | "
                 "replicas lower > upper | p (lower more) |")
        L.append("|" + " --- |" * 13)
        for p in self.protocols:
            for phi in self.phis(p):
                b = self.bottom[(p, self.main, phi)]
                L.append(f"| `{p}` | {g(phi)} | {b['lower_bonds']} / {b['upper_bonds']} / {b['middle_bonds']} | "
                         f"{b['lower_ruptured']} / {b['upper_ruptured']} | {g(b['lower_median'])} | "
                         f"{g(b['upper_median'])} | {g(b['p_less'], 2)} | {g(b['onset_t'])} | {g(b['lower_ke'])} | "
                         f"{g(b['upper_ke'])} | {ci(b['diff'], b['diff_lo'], b['diff_hi'])} | "
                         f"{b['higher']}/{b['onset_replicas']} | {g(b['ke_p'], 2)} |")
        L.append("\n(Median `inf`: more than half of the bonds never ruptured.)\n")
        # integrators
        L.append("## Fixed against multirate\n" if (self.main, self.compare) in (("multirate", "fixed"), ("multirate", ""))
                 else f"## Fixed against multirate (here: `{self.compare}` against `{self.main}`)\n")
        if not self.comparison:
            L.append("Not run: " + ("the study ran no comparison integrator." if not self.compare else
                                    f"no protocol and phi with runs of both `{self.main}` and `{self.compare}`.") + "\n")
        for res in self.comparison:
            L.append(f"`{self.compare}` against `{self.main}` at protocol `{res['protocol']}`, phi = {g(res['phi'])} "
                     f"({len(self.group(res['protocol'], res['phi'], self.compare))} and "
                     f"{len(self.group(res['protocol'], res['phi']))} replicas; integrator_comparison.csv). Rule: two "
                     f"values agree when their {g(100 * LEVEL)} % intervals overlap (the survival curves: when their "
                     f"bands overlap at every sample) or when they differ by at most {g(EQUIVALENT_PERCENT)} % "
                     "(replicas that coincide give intervals of zero width, one replica none); bias = ({self.compare} - {self.main}) / {self.main}, its "
                     "interval a bootstrap over both sets of replicas (for k_d: the pooled fit redone on each "
                     "resample).\n")
            L.append(f"| quantity | {self.main} | {self.compare} | intervals overlap | bias % | agree |")
            L.append("| --- | --- | --- | --- | --- | --- |")
            for q in res["quantities"]:
                note = f" ({q['note']})" if q.get("note") else ""
                L.append(f"| {q['name']}{note} | {ci(*q['main'])} | {ci(*q['compare'])} | "
                         f"{ {True: 'yes', False: 'no', None: 'no interval'}[q['overlap']] } | {ci(*q['bias'])} | "
                         f"{ {True: 'yes', False: '**no**', None: 'undecided'}[q['agree']] } |")
            disagree = [q for q in res["quantities"] if q["agree"] is False]
            unjudged = "".join(f" {q['name']}: no interval (one replica on a side) and a difference of "
                               f"{ci(*q['bias'])} %." for q in res["unjudged"])
            if res["agree"] is None:
                L.append("\nVerdict: **undecided**: every quantity that can be judged agrees, but some have no "
                         f"interval (one replica on a side) and differ by more than {g(EQUIVALENT_PERCENT)} %."
                         + unjudged + "\n")
            elif res["agree"]:
                L.append("\nVerdict: **the two integrators agree** (by the rule above) on every quantity.\n")
            else:
                L.append("\nVerdict: **they differ** in " + "; ".join(
                    f"{q['name']} (bias {ci(*q['bias'])} %)" for q in disagree) + "." + unjudged + "\n")
        # causes
        L.append("## Causes of the differences\n")
        L.append("What the runs show, measured (main integrator; replica means with 95 % intervals). Largest drop: "
                 "the largest fall of the replica-mean N/N0 by bonds between two samples; before fit: share of the "
                 f"initial bonds' first ruptures before t* = {g(self.fit_from)}, where the paper's fit window opens.\n")
        L.append("Distinct sequences: how many replicas have a bond-event sequence (pairs and kinds, in order) of "
                 "their own; as the lattice: how many have the same sequence as the lattice run at that phi.\n")
        L.append("| protocol | phi | largest drop of N/N0 (bonds) | N/N0 at t* = fit start | before fit | "
                 "bed COM / d at t* = 0 | min (t*) | at end | mean KE / (4 pi d^2 gamma) at end | "
                 "distinct sequences | as the lattice |")
        L.append("|" + " --- |" * 11)
        facts = {}
        for p in self.protocols:
            for phi in self.phis(p):
                runs = self.group(p, phi)
                grid = common_grid(runs)
                nb = on_grid(runs, "bonds", grid).mean(axis=0)
                drops = nb[:-1] - nb[1:]
                k = int(np.argmax(drops)) if len(drops) else 0
                at_fit = float(np.interp(self.fit_from, grid, nb))
                com = on_grid(runs, "com", grid)
                cm = com.mean(axis=0)
                kmin = int(np.argmin(cm))
                end_com = boot_mean(com[:, -1], "comend", p, phi)
                end_ke = boot_mean(on_grid(runs, "ke", grid)[:, -1], "keend", p, phi)
                facts[(p, phi)] = dict(t_drop=float(grid[k + 1]) if len(drops) else NAN,
                                       drop=float(drops[k]) if len(drops) else NAN, at_fit=at_fit,
                                       final=float(nb[-1]), com0=float(cm[0]), com_end=end_com[0])
                drop_text = (f"{g(drops[k])}: {g(nb[k])} → {g(nb[k + 1])} at t* = {g(grid[k])} .. {g(grid[k + 1])}"
                             if len(drops) else "n/a (one sample)")
                sigs = [r.signature for r in runs]
                lattice = self.group("lattice", phi) if p != "lattice" else None
                as_lattice = (f"{sum(1 for x in sigs if x == lattice[0].signature)}/{len(runs)}" if lattice else "")
                facts[(p, phi)]["distinct"] = len(set(sigs))
                facts[(p, phi)]["as_lattice"] = as_lattice
                L.append(f"| `{p}` | {g(phi)} | {drop_text} | {g(at_fit)} | "
                         f"{g(self.causes[(p, self.main, phi)]['before'])} | {g(cm[0])} | {g(cm[kmin])} "
                         f"({g(grid[kmin])}) | {ci(*end_com)} | {ci(*end_ke)} | {len(set(sigs))}/{len(runs)} | "
                         f"{as_lattice} |")
        L.append("")
        for p in self.protocols:
            sentences = []
            bp = self.breakup_phis(p)
            early = [phi for phi in bp if finite(facts[(p, phi)]["t_drop"])
                     and facts[(p, phi)]["t_drop"] <= self.fit_from + 1e-9 and facts[(p, phi)]["drop"] > 0]
            zero = [phi for phi in bp if self.kin(p, phi, "bonds") is not None
                    and fnum(self.kin(p, phi, "bonds")["pooled_k_d"]) == 0.0]
            if bp:
                sentences.append(f"at {len(early)} of the {len(bp)} values of phi >= {g(BREAKUP_PHI)} the largest "
                                 f"drop of N/N0 ends by t* = {g(self.fit_from)}, before the fit window opens")
                sentences.append(f"the pooled k_d by bonds is exactly 0 (N/N0 constant in the window) at "
                                 f"{len(zero)} of them" + (f" (phi = {', '.join(g(x) for x in zero)})" if zero else ""))
                rising = [phi for phi in bp if facts[(p, phi)]["com_end"] > facts[(p, phi)]["com0"] + 1.0]
                sentences.append(f"the bed's COM ends more than 1 d above its start at {len(rising)} of them")
            many = [phi for phi in self.phis(p) if len(self.group(p, phi)) > 1]
            if many:
                same_all = [phi for phi in many if facts[(p, phi)]["distinct"] == 1]
                sentences.append(f"its replicas share one bond-event sequence at {len(same_all)} of the "
                                 f"{len(many)} values of phi with several replicas"
                                 + (f" (phi = {', '.join(g(x) for x in same_all)}): there the replicas do not "
                                    "sample different outcomes, and their intervals have zero width" if same_all
                                    else ""))
            if p in getattr(self, "claim1_facts", {}):
                c1 = self.claim1_facts[p]
                sentences.append(f"at phi = 0.01 the bed's COM goes from {g(c1['com0'])} d to a minimum of "
                                 f"{g(c1['cmin'])} d at t* = {g(c1['tmin'])}")
            if sentences:
                L.append(f"- `{p}`: " + "; ".join(sentences) + ".")
        if len(self.protocols) > 1:
            finals = []
            for p in self.protocols:
                bp = self.breakup_phis(p)
                if bp:
                    finals.append((np.mean([facts[(p, phi)]["final"] for phi in bp]), p))
            if len(finals) > 1:
                L.append("- Mean over phi >= " + g(BREAKUP_PHI) + " of the final N/N0 by bonds: " + ", ".join(
                    f"`{p}` {g(v)}" for v, p in sorted(finals)) + " (the lower, the more complete the break-up).")
        L.append("\nThe physics behind the lattice protocol's behaviour (the first shock decides the run; the bed "
                 "then flies as a block) is discussed in docs/physics.md, \"Breakage kinetics on the paper's "
                 "scene\".\n")
        # figures
        L.append("## Figures\n")
        describe = {
            "fig2": "mean agglomerate KE / (4 pi d^2 gamma) against t*, per phi (paper Fig. 2)",
            "fig4": "phi = 0.01: bed COM / d and N/N0 by both criteria (paper Fig. 4)",
            "fig5": "phi = 5: bed COM / d and N/N0 by both criteria (paper Fig. 5)",
            "fig6": "N/N0 on a log scale with the pooled first-order fits; phi = 17 and every phi (paper Fig. 6)",
            "fig7": "pooled k_d against phi with 95 % intervals and the fitted ln k_d line (paper Fig. 7)",
            "fig3": "the agglomerate in the x-z plane at phi = 10, coloured by KE / (pi d^2 gamma) (paper Fig. 3)",
            "bond_survival": "survival of the initial bonds against t*, per phi",
            "event_rates": "bond ruptures and formations per period against t*, per phi",
            "bottom_first": "first rupture of each initial bond against its initial height, per phi",
            "fixed_vs_multirate": f"{self.compare or 'comparison'} against {self.main}: N/N0, survival, k_d",
        }
        for name in self.figures:
            stem = name.rsplit(".", 1)[0]
            kind = next((k for k in describe if stem == k or stem.startswith(k + "_")), None)
            note = self.figure_notes.get(name)
            L.append(f"- [`figures/{name}`](figures/{name}): {describe.get(kind, '')}"
                     + (f" ({note})" if note else "") + ".")
        for name, why in self.skipped:
            L.append(f"- `figures/{name}`: not drawn: {why}.")
        L.append("\n## Files\n")
        L.append("Written by this script into the study folder: `bond_stats.csv`, `bond_survival.csv`, "
                 "`event_rates.csv`, `bottom_first.csv`" + (", `integrator_comparison.csv`" if self.comparison else "")
                 + ". The study's own files (kinetics.csv, replica_fits.csv, mean_series.csv, phi_fits.csv, "
                 "runs/) are described in docs/breakage.md.\n")
        L.append(f"This file was generated by `tools/report_breakage.py {out_arg} {docs_arg}`; do not edit it by "
                 "hand.\n")
        os.makedirs(self.docs, exist_ok=True)
        path = os.path.join(self.docs, "reproduction.md")
        with open(path, "w") as f:
            f.write("\n".join(L))
        self.written.append(path)


def main(argv):
    if len(argv) not in (2, 3) or argv[1] in ("-h", "--help"):
        print(__doc__, file=sys.stderr)
        return 2
    out = argv[1]
    docs = argv[2] if len(argv) == 3 else "docs"
    try:
        report = Report(out, docs)
    except InputError as e:
        print(f"report_breakage.py: {e}", file=sys.stderr)
        return 2
    report.bond_statistics()
    report.bottom_first()
    report.integrator_comparison()
    report.figures_all()
    report.markdown(out, docs)
    for p in report.written:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
