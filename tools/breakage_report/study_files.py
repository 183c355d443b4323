"""Reading the output folder of `dem study breakage`: the files and columns it must hold
(InputError when it does not), the study's settings (study.csv), one Run per runs/<run_id>/
folder reduced to what the report needs, and the Study that groups the runs by (protocol,
integrator, phi) next to the study's own kinetics.csv, mean_series.csv and phi_fits.csv.
"""
import csv
import math
import os
import sys
import warnings

import numpy as np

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
CRITERIA = ("bonds", "contacts")  # the two cluster criteria; also the names of Run's N/N0 series
NAN = float("nan")


class InputError(Exception):
    """The output folder lacks a file or column the report needs (exit status 2)."""


# --- numbers as the study's files write them ------------------------------------------------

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


# --- reading files ---------------------------------------------------------------------------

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
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except ValueError as e:
            raise InputError(f"{path}: not a numeric table ({e})")
    if data.size == 0:
        data = np.zeros((0, len(header)))
    return {name: data[:, k] for k, name in enumerate(header)}


def read_invocations(out):
    """OUT/invocations.csv (one row per invocation of the study command) as rows, [] without it."""
    path = os.path.join(out, "invocations.csv")
    if not os.path.exists(path):
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def load_index(out):
    """Checks OUT and reads its index files: (study.csv as a dict, the rows of runs.csv, every
    table of REQUIRED and OPTIONAL by file name, None for an absent optional one)."""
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


# --- the data model ----------------------------------------------------------------------------

class Run:
    """What the report needs of one run; the per-particle table is reduced here and dropped.

    ke_onset: the onset sample is the first where the agglomerate's mean KE / (pi d^2 gamma)
    exceeds it; broken_tol: N/N0 <= (1 + broken_tol)/N0 is complete break-up (one particle).
    frames_wanted: keep the agglomerate snapshots that Fig. 3 draws."""

    def __init__(self, out, row, d, frames_wanted, ke_onset, broken_tol):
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
        self._reduce_agglomerate(a, d, frames_wanted, ke_onset, broken_tol)
        self._bonds(d)

    def _reduce_agglomerate(self, a, d, frames_wanted, ke_onset, broken_tol):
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
        # Onset sample: the first where the mean KE / (pi d^2 gamma) exceeds ke_onset.
        mean_ke = np.nanmean(ke, axis=1)
        above = np.nonzero(mean_ke > ke_onset)[0]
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
            for k in self._frame_samples(ts, broken_tol):
                self.frames.append((float(ts[k]), x[k] / d, y[k] / d, z[k] / d, ke[k].copy()))

    def _frame_samples(self, ts, broken_tol):
        """t* = 0, the first samples where the bonded cluster falls a quarter, half and three
        quarters of the way to its final size, and complete break-up (or the last sample)."""
        f = np.interp(ts, self.t, self.bonds)
        broken = np.nonzero(f <= (1 + broken_tol) / self.n0)[0]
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


class Study:
    """One output folder of `dem study breakage`: its settings (study.csv) and derived
    constants, the runs grouped by (protocol, integrator, phi) with replicas in order, and the
    study's own kinetics.csv, mean_series.csv and phi_fits.csv keyed the same way.

    Raises InputError when the folder lacks a file or column. ke_onset, broken_tol: see Run;
    snapshot_phi: the phi whose lowest replica per protocol keeps its snapshots (Fig. 3)."""

    def __init__(self, out, ke_onset, broken_tol, snapshot_phi):
        self.out = out
        self.settings, rows, self.tables = load_index(out)
        st = self.settings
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
        # The runs whose snapshots Fig. 3 shows: the lowest replica per protocol at snapshot_phi.
        snapshots = {}
        for r in rows:
            if r["integrator"] == self.main and same(r["phi_key"], snapshot_phi):
                if r["protocol"] not in snapshots or r["replica_n"] < snapshots[r["protocol"]]["replica_n"]:
                    snapshots[r["protocol"]] = r
        snapshot_ids = {r["run_id"] for r in snapshots.values()}
        self.runs = []
        tty = sys.stderr.isatty()
        for k, r in enumerate(rows):
            if tty:
                print(f"\rreading run {k + 1} of {len(rows)}", end="", file=sys.stderr, flush=True)
            self.runs.append(Run(out, r, self.d, r["run_id"] in snapshot_ids, ke_onset, broken_tol))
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
        """The phi values run for protocol (by the main integrator unless told), ascending."""
        integrator = integrator or self.main
        return sorted({k[2] for k in self.groups if k[0] == protocol and k[1] == integrator})

    def group(self, protocol, phi, integrator=None):
        """The runs (replicas in order) of protocol at phi, or None when none was run."""
        integrator = integrator or self.main
        for k, v in self.groups.items():
            if k[0] == protocol and k[1] == integrator and same(k[2], phi):
                return v
        return None

    def kin(self, protocol, phi, criterion, integrator=None):
        """The row of kinetics.csv, or None."""
        integrator = integrator or self.main
        for k, v in self.kinetics.items():
            if k[0] == protocol and k[1] == integrator and same(k[2], phi) and k[3] == criterion:
                return v
        return None

    def mseries(self, protocol, phi, criterion, integrator=None):
        """The replica-mean curve of mean_series.csv as rows (t*, mean, low, high), or None."""
        integrator = integrator or self.main
        for k, v in self.mean_series.items():
            if k[0] == protocol and k[1] == integrator and same(k[2], phi) and k[3] == criterion:
                return v
        return None
