"""The report's own statistics of a Study and the rules it judges the paper's claims by: the
settings (every rule in reproduction.md is printed from these constants), percentile bootstraps
over replicas, the first-order fits, per-bond statistics (bond_stats.csv), survival of the
initial bonds (bond_survival.csv), event rates (event_rates.csv), the bottom-first tests
(bottom_first.csv), the integrator comparison (integrator_comparison.csv), the verdicts on
claims 1 to 6 and the measured facts behind the differences between protocols.
"""
import math
import zlib

import numpy as np
from scipy import stats

from .study_files import CRITERIA, NAN, common_grid, finite, fnum, on_grid, same, canon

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


# --- printing numbers ----------------------------------------------------------------------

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


# --- intervals -------------------------------------------------------------------------------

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


def lower_or_value(x, lo):
    """The lower bound of an interval, or the value itself when there is none (one replica)."""
    return lo if finite(lo) else x


# --- first-order fits ----------------------------------------------------------------------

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


def pooled_kd_deviation(study):
    """Largest relative difference between the pooled k_d recomputed here from the runs' series
    and the one in kinetics.csv (main integrator, both criteria)."""
    max_dev = 0.0
    for p in study.protocols:
        for phi in study.phis(p):
            for crit in CRITERIA:
                k = study.kin(p, phi, crit)
                if k is None:
                    continue
                runs = study.group(p, phi)
                grid = common_grid(runs)
                mine = pooled_first_order(grid, on_grid(runs, crit, grid), study.fit_from, study.n0)
                theirs = fnum(k["pooled_k_d"])
                if finite(mine) and finite(theirs):
                    max_dev = max(max_dev, abs(mine - theirs) / max(abs(theirs), 1e-300) if theirs else abs(mine))
    return max_dev


# --- 1. per-bond statistics ------------------------------------------------------------------

def survival_curves(study):
    """(protocol, integrator, phi) -> (grid, mean, low, high, per-replica curves) of the share of
    the initial bonds not yet ruptured."""
    survival = {}
    for key, runs in sorted(study.groups.items()):
        grid = common_grid(runs)
        surv = np.array([r.survival(grid) for r in runs])
        mean, lo, hi = boot_mean(surv, "survival", *key)
        survival[key] = (grid, mean, lo, hi, surv)
    return survival


def event_rates(study):
    """(protocol, integrator, phi) -> (bin edges, replica-mean ruptures per period, formations per
    period after t = 0, bin width)."""
    rates = {}
    sample = fnum(study.settings.get("sample_t_star"))
    for key, runs in sorted(study.groups.items()):
        end = max(r.end for r in runs)
        width = max(end / 50.0, sample if finite(sample) else 0.0)
        nbins = max(1, int(math.ceil(end / width - 1e-9)))
        edges = np.arange(nbins + 1) * width
        rup = np.array([np.histogram(np.clip(r.rupture_times, 0, edges[-1]), edges)[0] for r in runs]) / width
        form = np.array([np.histogram(np.clip(r.formation_times, 0, edges[-1]), edges)[0]
                         for r in runs]) / width
        rates[key] = (edges, rup.mean(axis=0), form.mean(axis=0), width)
    return rates


def bond_summary(study, survival, protocol, phi):
    """The per-bond row of reproduction.md for protocol at phi (main integrator)."""
    runs = study.group(protocol, phi)
    key = (protocol, study.main, phi)
    init = np.array([r.initial_count for r in runs])
    rup_share = [np.isfinite(r.initial_ruptures).mean() if r.initial_count else NAN for r in runs]
    allr = np.concatenate([r.initial_ruptures for r in runs])
    fin = allr[np.isfinite(allr)]
    vns = [b["vn"] for r in runs for b in r.bond_rows if b["initial"] and finite(b["vn"])]
    surv = survival[key]
    return dict(
        initial_bonds=init.mean(),
        ruptured=boot_mean(rup_share, 'rup', *key),
        median_first_rupture=float(np.median(fin)) if len(fin) else None,
        survival_at_end=(surv[1][-1], surv[2][-1], surv[3][-1]),
        ruptures_per_bond=boot_mean([r.ruptures_per_bond for r in runs], 'rpb', protocol, phi, study.main),
        reformations_per_bond=boot_mean([r.reformations_per_bond for r in runs], 'ref', *key),
        new_pairs=np.mean([r.new_pairs for r in runs]),
        before_fit=(fin < study.fit_from).sum() / len(allr) if len(allr) else NAN,
        mean_abs_vn=float(np.mean(np.abs(vns))) if vns else None)


def write_bond_stats(runs, path):
    with open(path, "w") as f:
        f.write("protocol,integrator,phi,replica,i,j,initial,formed_t_star,first_rupture_t_star,lifetime_periods,"
                "rupture_normal_velocity_m_per_s,ruptures,reformations,height_over_d\n")
        for run in runs:
            for b in run.bond_rows:
                f.write(",".join([run.protocol, run.integrator, g(run.phi, 10), str(run.replica), str(b["i"]),
                                  str(b["j"]), "1" if b["initial"] else "0", w17(b["formed"]),
                                  w17(b["first_rupture"]) if finite(b["first_rupture"]) else "",
                                  w17(b["lifetime"]), w17(b["vn"]) if finite(b["vn"]) else "",
                                  str(b["ruptures"]), str(b["reformations"]), w17(b["height"])]) + "\n")


def write_bond_survival(survival, path):
    with open(path, "w") as f:
        f.write("protocol,integrator,phi,t_star,surviving_fraction,low,high\n")
        for key, (grid, mean, lo, hi, _) in survival.items():
            for t, m, a, b in zip(grid, mean, lo, hi):
                f.write(f"{key[0]},{key[1]},{g(key[2], 10)},{w17(t)},{w17(m)},{w17(a)},{w17(b)}\n")


def write_event_rates(rates, path):
    with open(path, "w") as f:
        f.write("protocol,integrator,phi,t_star_bin_start,ruptures_per_period,formations_per_period\n")
        for key, (edges, rup, form, _) in rates.items():
            for k in range(len(edges) - 1):
                f.write(f"{key[0]},{key[1]},{g(key[2], 10)},{w17(edges[k])},{w17(rup[k])},{w17(form[k])}\n")


# --- 2. bottom first -------------------------------------------------------------------------

BOTTOM_FIRST_COLUMNS = [
    "protocol", "integrator", "phi", "replicas", "lower_bonds", "upper_bonds", "middle_bonds",
    "lower_ruptured", "upper_ruptured", "lower_median_first_rupture_t_star",
    "upper_median_first_rupture_t_star", "rupture_u", "rupture_p_lower_first", "rupture_p_two_sided",
    "onset_t_star", "onset_replicas", "lower_particles", "upper_particles", "lower_mean_ke_over_surface",
    "upper_mean_ke_over_surface", "ke_difference", "ke_difference_low", "ke_difference_high",
    "replicas_lower_higher", "ke_u", "ke_p_lower_higher", "rupture_lower_first", "ke_lower_higher",
    "onset_at_first_sample"]


def bottom_first_group(runs, key):
    """Claim 6 at one (protocol, integrator, phi): (a) do the initial bonds of the lower half rupture
    first, (b) do the lower-half particles carry more KE at the onset sample."""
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
    return res


def bottom_first(study):
    """(protocol, integrator, phi) -> the bottom-first tests of that group."""
    return {key: bottom_first_group(runs, key) for key, runs in sorted(study.groups.items())}


def write_bottom_first(bottom, path):
    with open(path, "w") as f:
        f.write(",".join(BOTTOM_FIRST_COLUMNS) + "\n")
        for key, res in bottom.items():
            vals = [key[0], key[1], g(key[2], 10), res["replicas"], res["lower_bonds"], res["upper_bonds"],
                    res["middle_bonds"], res["lower_ruptured"], res["upper_ruptured"], res["lower_median"],
                    res["upper_median"], res["u"], res["p_less"], res["p_two"], res["onset_t"],
                    res["onset_replicas"], res["lower_particles"], res["upper_particles"], res["lower_ke"],
                    res["upper_ke"], res["diff"], res["diff_lo"], res["diff_hi"], res["higher"], res["ke_u"],
                    res["ke_p"], int(res["rupture_ok"]), int(res["ke_ok"]), res["onset_unresolved"]]
            f.write(",".join(w17(float(v)) if isinstance(v, (float, np.floating)) else w17(v)
                             for v in vals) + "\n")


# --- 3. integrator comparison ----------------------------------------------------------------

def agree(q):
    """True: the intervals overlap, or the values differ by at most EQUIVALENT_PERCENT; None: no
    interval and a larger difference; False otherwise."""
    if q["overlap"]:
        return True
    a, b, bias = q["main"][0], q["compare"][0], q["bias"][0]
    if (finite(bias) and abs(bias) <= EQUIVALENT_PERCENT) or (finite(a) and a == b):
        return True
    return None if q["overlap"] is None else False


def judge_quantity(name, a, b, bias):
    """One compared quantity: a, b: (value, low, high) of the main and the comparison integrator;
    bias: (percent, low, high)."""
    a = tuple(float(v) for v in a)
    b = tuple(float(v) for v in b)
    if not all(finite(v) for v in (a[1], a[2], b[1], b[2])):
        overlap = None  # one replica on a side: no interval to judge by
    else:
        overlap = bool(a[1] <= b[2] + 1e-15 and b[1] <= a[2] + 1e-15)
    q = dict(name=name, main=a, compare=b, overlap=overlap, bias=bias)
    q["agree"] = agree(q)
    return q


def compare_group(study, p, phi):
    """The comparison integrator against the main one at protocol p and phi."""
    a, b = study.group(p, phi), study.group(p, phi, study.compare)
    res = dict(protocol=p, phi=phi, quantities=[])
    for crit in CRITERIA:
        ka, kb = study.kin(p, phi, crit), study.kin(p, phi, crit, study.compare)
        va = [fnum(ka[c]) if ka else NAN for c in ("pooled_k_d", "pooled_low", "pooled_high")]
        vb = [fnum(kb[c]) if kb else NAN for c in ("pooled_k_d", "pooled_low", "pooled_high")]
        attr = "bonds" if crit == "bonds" else "contacts"
        grid = common_grid(a + b)
        ya, yb = on_grid(a, attr, grid), on_grid(b, attr, grid)

        def pooled(y, grid=grid):
            return pooled_first_order(grid, y, study.fit_from, study.n0)
        bias = boot_ratio_percent(ya, yb, pooled, "kd_bias", p, phi, crit)
        if finite(va[1]) and finite(va[2]) and va[1] <= 0.0 <= va[2]:
            bias = (NAN, NAN, NAN)  # a percentage of a rate whose interval holds 0 means nothing
        res["quantities"].append(judge_quantity(f"pooled k_d by {crit} (per period)", va, vb, bias))
        fa = [fnum(ka[c]) if ka else NAN for c in ("final_mean", "final_low", "final_high")]
        fb = [fnum(kb[c]) if kb else NAN for c in ("final_mean", "final_low", "final_high")]
        last_a = np.array([getattr(r, attr)[-1] for r in a])
        last_b = np.array([getattr(r, attr)[-1] for r in b])
        bias = boot_ratio_percent(last_a, last_b, np.mean, "final_bias", p, phi, crit)
        res["quantities"].append(judge_quantity(f"final N/N0 by {crit}", fa, fb, bias))
    ra = np.array([r.ruptures_per_bond for r in a])
    rb = np.array([r.ruptures_per_bond for r in b])
    va = boot_mean(ra, "rpb", p, phi, study.main)
    vb = boot_mean(rb, "rpb", p, phi, study.compare)
    bias = boot_ratio_percent(ra, rb, np.mean, "rpb_bias", p, phi)
    res["quantities"].append(judge_quantity("ruptures per bond", va, vb, bias))
    # Both step functions evaluated exactly on one grid (interpolating a step between two
    # slightly different sample grids would invent differences).
    grid = common_grid(a + b)
    ma_, la_, ha_ = boot_mean(np.array([r.survival(grid) for r in a]), "survival", p, study.main, phi)
    mb_, lb_, hb_ = boot_mean(np.array([r.survival(grid) for r in b]), "survival", p, study.compare, phi)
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
    res["quantities"][-1]["agree"] = agree(res["quantities"][-1])
    verdicts = [q["agree"] for q in res["quantities"]]
    res["agree"] = False if False in verdicts else (None if None in verdicts else True)
    res["unjudged"] = [q for q in res["quantities"] if q["agree"] is None]
    return res


def integrator_comparison(study):
    """Every (protocol, phi) run by both integrators (restricted to the study's compare_protocol
    and compare_phi when set), compared; [] when the study ran no comparison integrator."""
    if not study.compare:
        return []
    want_phi = fnum(study.settings.get("compare_phi"))
    want_protocol = study.settings.get("compare_protocol", "").strip()
    pairs = []
    for (p, i, phi) in study.groups:
        if i != study.compare:
            continue
        if want_protocol and p != want_protocol:
            continue
        if finite(want_phi) and not same(phi, canon(want_phi)):
            continue
        if study.group(p, phi) is not None:
            pairs.append((p, phi))
    return [compare_group(study, p, phi) for p, phi in sorted(pairs)]


def write_integrator_comparison(study, comparison, path):
    with open(path, "w") as f:
        f.write("protocol,phi,quantity,main_integrator,main_value,main_low,main_high,compare_integrator,"
                "compare_value,compare_low,compare_high,cis_overlap,bias_percent,bias_low,bias_high,agree,note\n")
        for res in comparison:
            for q in res["quantities"]:
                f.write(",".join([res["protocol"], g(res["phi"], 10), f"\"{q['name']}\"", study.main,
                                  *(w17(float(v)) for v in q["main"]), study.compare,
                                  *(w17(float(v)) for v in q["compare"]),
                                  {True: "1", False: "0", None: ""}[q["overlap"]],
                                  *(w17(float(v)) for v in q["bias"]),
                                  {True: "1", False: "0", None: ""}[q["agree"]],
                                  f"\"{q.get('note', '')}\""]) + "\n")


class StudyStatistics:
    """The tables the report computes from a Study's runs: survival, event rates, bottom-first
    tests and the integrator comparison (each keyed as the Study's groups)."""

    def __init__(self, study):
        self.study = study
        self.survival = survival_curves(study)
        self.rates = event_rates(study)
        self.bottom = bottom_first(study)
        self.comparison = integrator_comparison(study)

    def write_csvs(self, out_path):
        """Writes the CSV files; out_path(name) gives the path of each. Returns the paths in order."""
        paths = [out_path("bond_stats.csv")]
        write_bond_stats(self.study.runs, paths[-1])
        paths.append(out_path("bond_survival.csv"))
        write_bond_survival(self.survival, paths[-1])
        paths.append(out_path("event_rates.csv"))
        write_event_rates(self.rates, paths[-1])
        paths.append(out_path("bottom_first.csv"))
        write_bottom_first(self.bottom, paths[-1])
        if self.study.compare:
            paths.append(out_path("integrator_comparison.csv"))
            write_integrator_comparison(self.study, self.comparison, paths[-1])
        return paths


# --- the claims ------------------------------------------------------------------------------

def breakup_phis(study, protocol):
    return [phi for phi in study.phis(protocol) if phi >= BREAKUP_PHI - 1e-9]


def tally(oks):
    if not oks:
        return "not tested"
    if all(oks):
        return "holds"
    if not any(oks):
        return "does not hold"
    return "partly"


def claim1(study, protocol):
    """Returns (text, verdict, facts): facts of the bed's COM at phi = 0.01, None when not run."""
    runs = study.group(protocol, 0.01)
    if runs is None:
        return ("phi = 0.01 not run", "not tested", None)
    kb, kc = study.kin(protocol, 0.01, "bonds"), study.kin(protocol, 0.01, "contacts")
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
    facts = dict(com0=float(mean[0]), cmin=float(mean[first][kmin]), tmin=float(grid[first][kmin]), p2p=p2p)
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
    return (text + " (" + ", ".join(why) + ")", verdict, facts)


def claim2(study, protocol):
    parts, oks = [], []
    for phi in breakup_phis(study, protocol):
        kb, kc = study.kin(protocol, phi, "bonds"), study.kin(protocol, phi, "contacts")
        if kb is None:
            continue
        n, k = int(fnum(kb["replicas"])), int(fnum(kb["broken_replicas"]))
        lo, hi = clopper_pearson(k, n)
        kc_n = int(fnum(kc["broken_replicas"])) if kc else None
        runs = study.group(protocol, phi)
        at_end = sum(1 for r in runs if r.bonds[-1] <= (1 + BROKEN_TOL) / r.n0)
        parts.append(f"phi {g(phi)}: {k}/{n} reach N = 1 by bonds [{g(lo)}, {g(hi)}]"
                     + (f", {kc_n}/{n} by contacts" if kc else "") + f"; {at_end}/{len(runs)} at N = 1 at the end")
        oks.append(k == n if n else False)
    if not parts:
        return (f"no phi >= {g(BREAKUP_PHI)} run", "not tested")
    return ("; ".join(parts), tally(oks))


def claim3(study, protocol):
    parts, oks = [], []
    for phi in breakup_phis(study, protocol):
        kb = study.kin(protocol, phi, "bonds")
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
    return ("; ".join(parts), tally(oks))


def claim4(study, protocol):
    phis = study.phis(protocol)
    positive = [phi for phi in phis if (study.kin(protocol, phi, "bonds") is not None
                                        and fnum(study.kin(protocol, phi, "bonds")["pooled_k_d"]) > 0)]
    texts = []
    verdict = None
    for crit in CRITERIA:
        fit = study.phi_fits.get((protocol, study.main, crit))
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


def claim5(study, protocol):
    parts, oks = [], []
    lowest = None
    for phi in study.phis(protocol):
        runs = study.group(protocol, phi)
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


def claim6(study, bottom, protocol):
    parts, oks = [], []
    for phi in breakup_phis(study, protocol):
        b = bottom.get((protocol, study.main, phi))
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


def judge_claims(study, bottom, protocol):
    """The six claims for one protocol: ([(text, verdict)] in the paper's order, the bed's COM
    facts at phi = 0.01 or None)."""
    text1, verdict1, facts = claim1(study, protocol)
    cells = [(text1, verdict1), claim2(study, protocol), claim3(study, protocol), claim4(study, protocol),
             claim5(study, protocol), claim6(study, bottom, protocol)]
    return cells, facts


# --- what the runs show about the causes -----------------------------------------------------

def cause_facts(study, protocol, phi):
    """Measured facts of protocol at phi (main integrator): the largest drop of the replica-mean
    N/N0 by bonds, N/N0 at the fit start, the bed's COM, the final KE, how many replicas have a
    bond-event sequence of their own and how many the lattice run's."""
    runs = study.group(protocol, phi)
    grid = common_grid(runs)
    nb = on_grid(runs, "bonds", grid).mean(axis=0)
    drops = nb[:-1] - nb[1:]
    k = int(np.argmax(drops)) if len(drops) else 0
    com = on_grid(runs, "com", grid)
    cm = com.mean(axis=0)
    kmin = int(np.argmin(cm))
    end_com = boot_mean(com[:, -1], "comend", protocol, phi)
    end_ke = boot_mean(on_grid(runs, "ke", grid)[:, -1], "keend", protocol, phi)
    sigs = [r.signature for r in runs]
    lattice = study.group("lattice", phi) if protocol != "lattice" else None
    return dict(
        replicas=len(runs),
        # the largest drop: from level_before at t_before to level_after at t_drop (None: one sample)
        drop=drops[k] if len(drops) else None,
        level_before=nb[k] if len(drops) else None, level_after=nb[k + 1] if len(drops) else None,
        t_before=grid[k] if len(drops) else None, t_drop=float(grid[k + 1]) if len(drops) else NAN,
        at_fit=float(np.interp(study.fit_from, grid, nb)), final=float(nb[-1]),
        com0=cm[0], com_min=cm[kmin], t_com_min=grid[kmin], com_end=end_com, ke_end=end_ke,
        distinct=len(set(sigs)),
        as_lattice=sum(1 for x in sigs if x == lattice[0].signature) if lattice else None)
