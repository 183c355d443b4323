"""Writing DOCS/reproduction.md: what was run, the paper's claims against the results (the
verdict rules printed from the constants of statistics.py), the breakage kinetics of the study,
per-bond and bottom-first tables, the integrator comparison, the measured causes of the
differences between protocols, and the list of figures and files.
"""
import os

import math

import numpy as np

from .study_files import CRITERIA, finite, fnum
from .statistics import (BOOTSTRAP, BREAKUP_PHI, COLLAPSE_D, EN_BLOC_D, EQUIVALENT_PERCENT, INTACT_LOW, KE_ONSET,
                         LEVEL, MIDDLE_TOL_D, P_VALUE, R2_FIRST_ORDER, R2_LINEAR, bond_summary, breakup_phis,
                         cause_facts, ci, g, judge_claims, pooled_kd_deviation)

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
PAPER_CLAIMS = [
    "(1) phi = 0.01: the agglomerate stays intact and moves en bloc with the bed; the bed's COM drops by "
    "collapse, then oscillates (Fig. 4)",
    "(2) phi >= 5: the agglomerate completely disintegrates (conclusions; Fig. 5)",
    "(3) breakage is first order from t* = 0.02 until complete deagglomeration (section 3.3, Fig. 6)",
    "(4) ln k_d is linear in phi, k_d ~ exp(phi) (Fig. 7)",
    "(5) for phi >= 5 the agglomerate particles' KE exceeds the surface energy (Fig. 2)",
    "(6) particles at the bottom of the agglomerate gain energy first and break first (Fig. 3)",
]
FIGURE_KINDS = {  # figure name stem (before "_<protocol>") -> what it shows; {compare}, {main}: integrators
    "fig2": "mean agglomerate KE / (4 pi d^2 gamma) against t*, per phi (paper Fig. 2)",
    "fig4": "phi = 0.01: bed COM / d and N/N0 by both criteria (paper Fig. 4)",
    "fig5": "phi = 5: bed COM / d and N/N0 by both criteria (paper Fig. 5)",
    "fig6": "N/N0 on a log scale with the pooled first-order fits; phi = 17 and every phi (paper Fig. 6)",
    "fig7": "pooled k_d against phi with 95 % intervals and the fitted ln k_d line (paper Fig. 7)",
    "fig3": "the agglomerate in the x-z plane at phi = 10, coloured by KE / (pi d^2 gamma) (paper Fig. 3)",
    "bond_survival": "survival of the initial bonds against t*, per phi",
    "event_rates": "bond ruptures and formations per period against t*, per phi",
    "bottom_first": "first rupture of each initial bond against its initial height, per phi",
    "fixed_vs_multirate": "{compare} against {main}: N/N0, survival, k_d",
}


def source_relative(path):
    """`path` relative to this source tree when it lies inside it (the study records the
    settling scene's absolute path; the report should not name the machine's folders)."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    if path and os.path.isabs(path) and os.path.commonpath([root, os.path.abspath(path)]) == root:
        return os.path.relpath(path, root)
    return path


def protocol_meaning(name, study):
    """What the initial-state protocol `name` is, in words; study: the settings of study.csv."""
    n0 = study.get("n0", "N0")
    size = study.get("perturbation_m", "").strip()
    size = f"about {g(fnum(size))} m" if finite(fnum(size)) else "a tiny amount"
    settling = source_relative(study.get("settling_scene", "").strip())
    return {
        "lattice": "the paper's scene as written: a perfect simple cubic lattice at exact contact, the wall at "
                   "full speed at t = 0 (deterministic, so one replica)",
        "perturbed": f"the same lattice with every position displaced by {size} (seeded per replica): symmetry "
                     "breaking far below every energy scale, all agglomerate bonds present at t = 0",
        "settled": f"the bed first settled under gravity on a wall at rest{f' (`{settling}`)' if settling else ''}; "
                   f"the {g(fnum(n0))} particles nearest the bed's centre particle then become the agglomerate, "
                   "bonded where they touch; the wall starts at rest at its lowest point",
    }.get(name, "(no description in this script)")


def write_reproduction(study, statistics, figures, invocations, out_arg, docs_arg):
    """Writes DOCS/reproduction.md (DOCS = figures.docs) from a Study, its StudyStatistics, the
    Figures drawn and the study's invocations; out_arg, docs_arg: the command line's arguments,
    quoted in the file. Returns the path written."""
    claims, claim1_facts = {}, {}
    for p in study.protocols:
        claims[p], facts = judge_claims(study, statistics.bottom, p)
        if facts is not None:
            claim1_facts[p] = facts
    bonds = {(p, phi): bond_summary(study, statistics.survival, p, phi)
             for p in study.protocols for phi in study.phis(p)}
    lines = (what_was_run(study, invocations, out_arg, docs_arg) + claims_section(study, claims)
             + kinetics_section(study) + per_bond_section(study, statistics, bonds)
             + comparison_section(study, statistics) + cost_section(study)
             + causes_section(study, bonds, claim1_facts)
             + figures_section(study, statistics, figures, out_arg, docs_arg))
    os.makedirs(figures.docs, exist_ok=True)
    path = os.path.join(figures.docs, "reproduction.md")
    with open(path, "w") as f:
        f.write("\n".join(lines))
    return path


def what_was_run(study, invocations, out_arg, docs_arg):
    st = study.settings
    L = []

    def sv(key):
        v = st.get(key, "")
        return g(fnum(v), 6) if finite(fnum(v)) else (v or "(not recorded)")
    wall = fnum(st.get("wall_seconds"))
    run_wall = sum(fnum(r.row["wall_s"]) for r in study.runs if finite(fnum(r.row["wall_s"])))
    L.append("# Reproduction of the paper's results\n")
    L.append(f"Generated by `tools/report_breakage.py {out_arg} {docs_arg}` from the output folder of "
             "`dem study breakage`; do not edit by hand: rerun the command. Every number below is read from "
             "or computed from that folder; only the paper's own statements are quoted as claims.\n")
    L.append("## What was run\n")
    L.append(f"- Command: `{st.get('command', '(not recorded)')}`")
    this_time = st.get("runs_this_time", "").strip()
    reused = (f" ({this_time} of the {st.get('runs', len(study.runs))} runs were run by it, the others reused "
              "from an earlier invocation)") if this_time and this_time != st.get("runs", "") else ""
    L.append(f"- Wall time of the study command: {g(wall, 6)} s ({g(wall / 3600)} h) with {st.get('jobs', '?')} "
             f"job(s){reused}; the runs' own wall times add up to {g(run_wall, 6)} s. Date: "
             f"{st.get('date', '(not recorded)')}.")
    if len(invocations) > 1:
        total = sum(fnum(r["wall_seconds"]) for r in invocations)
        parts = "; ".join(f"{r['date_utc']}: {g(fnum(r['wall_seconds']), 6)} s, {r['runs_computed']} of "
                          f"{r['runs_in_plan']} runs computed, {r['jobs']} job(s)" for r in invocations)
        L.append(f"- The study was run in {len(invocations)} invocations (invocations.csv), {g(total, 6)} s "
                 f"({g(total / 3600)} h) of wall time in all: {parts}.")
    reps = []
    for p in study.protocols:
        counts = sorted({len(study.group(p, phi)) for phi in study.phis(p)})
        if counts:
            reps.append(f"`{p}` {counts[0]}" + (f" to {counts[-1]}" if counts[-1] != counts[0] else ""))
    limit = sv("low_phi_limit") if st.get("low_phi_limit", "").strip() else "the study's low-phi limit"
    L.append(f"- {len(study.runs)} runs; replicas per phi: {', '.join(reps)} (the study's setting: "
             f"{sv('replicas')}); phi values: {', '.join(g(p) for p in sorted({r.phi for r in study.runs}))}; "
             f"{sv('periods_long')} periods at phi <= {limit}, {sv('periods_short')} above; sampled every "
             f"{sv('sample_t_star')} periods; first-order fits from t* = {g(study.fit_from)} (the paper, section "
             f"3.3: from t* = 0.02). N0 = {study.n0}, d = {g(study.d)} m, surface energy "
             f"{sv('surface_energy_j_per_m2')} J/m^2, particle mass {sv('particle_mass_kg')} kg, "
             f"T = {g(study.period)} s.")
    L.append(f"- Integrator: `{study.main}`: {INTEGRATOR_WHY.get(study.main, 'see docs/physics.md')}."
             + (f" Comparison integrator: `{study.compare}` at protocol `{st.get('compare_protocol', '')}`, "
                f"phi = {sv('compare_phi')} (section \"Fixed against multirate\")." if study.compare else ""))
    L.append("- Protocols (initial states):")
    for p in study.protocols:
        L.append(f"  - `{p}`: {protocol_meaning(p, st)}.")
    L.append("")
    L.append("N is the largest cluster of agglomerate particles, by JKR bonds (\"bonds\") and by geometric "
             "contact r <= d (\"contacts\", the paper's criterion); docs/physics.md, \"Clusters\". Intervals "
             f"are {g(100 * LEVEL)} % bootstrap intervals over replicas ({st.get('bootstrap_samples', '?')} "
             f"resamples in the study's kinetics, {BOOTSTRAP} in this report's own statistics) unless said "
             "otherwise; with few replicas they are rough, and with one replica there is none (the value alone is "
             "given, and the verdict rules below compare the value itself).\n")
    return L


def claims_section(study, claims):
    L = []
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
    L.append("| the paper's claim | " + " | ".join(f"`{p}`" for p in study.protocols) + " |")
    L.append("| --- |" + " --- |" * len(study.protocols))
    for k, claim in enumerate(PAPER_CLAIMS):
        cells = [f"{claims[p][k][0]} → **{claims[p][k][1]}**" for p in study.protocols]
        L.append(f"| {claim} | " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    L.append("")
    return L


def kinetics_section(study):
    L = []
    L.append("## Breakage kinetics\n")
    L.append(f"First-order fits ln(N/N0) = c - k_d t* from t* = {g(study.fit_from)} until complete break-up "
             "(from kinetics.csv, written by the study). Pooled: the fit of the replica-mean N/N0, its window "
             "ending where the replicas that reached N = 1 begin to dominate the mean "
             "(dem/analysis/breakage_ensemble.hpp), its interval a bootstrap over replicas; mean: the mean of the replicas' own k_d; R^2: pooled (median over "
             "replicas); wins: replicas where the first-order model beats the step-then-plateau model by AIC; "
             "final: N/N0 at the end of the run; broken: replicas reaching N = 1. k_d is per period.\n")
    hdr = ["phi", "replicas"]
    for crit in CRITERIA:
        hdr += [f"{crit}: pooled k_d", "mean k_d", "R^2 (median)", "wins", "final N/N0", "broken"]
    for p in study.protocols:
        L.append(f"### `{p}` ({study.main})\n")
        L.append("| " + " | ".join(hdr) + " |")
        L.append("|" + " --- |" * len(hdr))
        for phi in study.phis(p):
            cells = [g(phi), str(len(study.group(p, phi)))]
            for crit in CRITERIA:
                k = study.kin(p, phi, crit)
                if k is None:
                    cells += ["n/a"] * 6
                    continue
                cells += [ci(fnum(k["pooled_k_d"]), fnum(k["pooled_low"]), fnum(k["pooled_high"])),
                          ci(fnum(k["mean_k_d"]), fnum(k["mean_low"]), fnum(k["mean_high"])),
                          f"{g(fnum(k['pooled_r_squared']))} ({g(fnum(k['median_r_squared']))})",
                          f"{k['first_order_wins']}/{k['comparisons']}",
                          ci(fnum(k["final_mean"]), fnum(k["final_low"]), fnum(k["final_high"])),
                          f"{k['broken_replicas']}/{k['replicas']}"]
            L.append("| " + " | ".join(cells) + " |")
        L.append("")
        for crit in CRITERIA:
            fit = study.phi_fits.get((p, study.main, crit))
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
             f"from kinetics.csv by at most {g(pooled_kd_deviation(study), 2)} (relative).\n")
    return L


def per_bond_section(study, statistics, bonds):
    L = []
    L.append("## Per-bond statistics\n")
    L.append("From events.csv and agglomerate.csv of every run (OUT/bond_stats.csv, one row per bonded pair; "
             "bond_survival.csv; event_rates.csv). Initial bonds: bonded at t = 0. Ruptured: share of the initial "
             "bonds ruptured at least once by the end; survival: share never ruptured, at the end; ruptures and "
             "re-formations per bond: over every pair ever bonded; new pairs: pairs first bonded after t = 0; "
             f"before fit: share of the initial bonds' first ruptures before t* = {g(study.fit_from)}; v_n: "
             "normal velocity at first rupture.\n")
    L.append("| protocol | phi | initial bonds per replica | ruptured | median first rupture t* | survival at end | "
             "ruptures per bond | re-formations per bond | new pairs per replica | before fit | mean abs. v_n (m/s) |")
    L.append("|" + " --- |" * 11)
    for p in study.protocols:
        for phi in study.phis(p):
            b = bonds[(p, phi)]
            median = b["median_first_rupture"]
            vn = b["mean_abs_vn"]
            L.append(f"| `{p}` | {g(phi)} | {g(b['initial_bonds'])} | "
                     f"{ci(*b['ruptured'])} | {g(median) if median is not None else 'none'} | "
                     f"{ci(*b['survival_at_end'])} | {ci(*b['ruptures_per_bond'])} | "
                     f"{ci(*b['reformations_per_bond'])} | {g(b['new_pairs'])} | {g(b['before_fit'])} | "
                     f"{g(vn) if vn is not None else 'n/a'} |")
    L.append("")
    L.append("Bottom first (bottom_first.csv; the claim-6 rule above): initial bonds in the lower and upper "
             "halves of the agglomerate, pooled over replicas.\n")
    L.append("| protocol | phi | lower / upper / middle bonds | ruptured lower / upper | median first rupture lower | "
             "upper | p (lower first) | onset t* | KE lower | KE upper | lower - upper (replica mean) | "
             "replicas lower > upper | p (lower more) |")
    L.append("|" + " --- |" * 13)
    for p in study.protocols:
        for phi in study.phis(p):
            b = statistics.bottom[(p, study.main, phi)]
            L.append(f"| `{p}` | {g(phi)} | {b['lower_bonds']} / {b['upper_bonds']} / {b['middle_bonds']} | "
                     f"{b['lower_ruptured']} / {b['upper_ruptured']} | {g(b['lower_median'])} | "
                     f"{g(b['upper_median'])} | {g(b['p_less'], 2)} | {g(b['onset_t'])} | {g(b['lower_ke'])} | "
                     f"{g(b['upper_ke'])} | {ci(b['diff'], b['diff_lo'], b['diff_hi'])} | "
                     f"{b['higher']}/{b['onset_replicas']} | {g(b['ke_p'], 2)} |")
    L.append("\n(Median `inf`: more than half of the bonds never ruptured.)\n")
    return L


def comparison_section(study, statistics):
    L = []
    L.append("## Fixed against multirate\n" if (study.main, study.compare) in (("multirate", "fixed"), ("multirate", ""))
             else f"## Fixed against multirate (here: `{study.compare}` against `{study.main}`)\n")
    if not statistics.comparison:
        L.append("Not run: " + ("the study ran no comparison integrator." if not study.compare else
                                f"no protocol and phi with runs of both `{study.main}` and `{study.compare}`.") + "\n")
    for res in statistics.comparison:
        L.append(f"`{study.compare}` against `{study.main}` at protocol `{res['protocol']}`, phi = {g(res['phi'])} "
                 f"({len(study.group(res['protocol'], res['phi'], study.compare))} and "
                 f"{len(study.group(res['protocol'], res['phi']))} replicas; integrator_comparison.csv). Rule: two "
                 f"values agree when their {g(100 * LEVEL)} % intervals overlap (the survival curves: when their "
                 f"bands overlap at every sample) or when they differ by at most {g(EQUIVALENT_PERCENT)} % "
                 "(replicas that coincide give intervals of zero width, one replica none); "
                 f"bias = ({study.compare} - {study.main}) / {study.main} (none for a k_d whose interval holds 0), its "
                 "interval a bootstrap over both sets of replicas (for k_d: the pooled fit redone on each "
                 "resample).\n")
        L.append(f"| quantity | {study.main} | {study.compare} | intervals overlap | bias % | agree |")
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
    return L


def cost_section(study):
    """Wall time per simulated period of the runs (runs.csv), by protocol, integrator and phi
    range, and the fixed-against-multirate ratio on the comparison ensemble's replicas."""
    L = ["## What the runs cost\n",
         "Wall seconds per simulated period (runs.csv: wall_s / periods), mean over the runs, on the "
         "machine the study ran on, all runs of the study at once on its jobs; t_c/50 = 3.17e-8 s is "
         "the fixed step and the multirate macro step near linear contacts.\n",
         "| protocol | integrator | phi | runs | periods each | wall s per period (mean, min - max) |",
         "| --- | --- | --- | --- | --- | --- |"]
    cells = {}
    for r in study.runs:
        per = fnum(r.row["wall_s"]) / fnum(r.row["periods"])
        low = r.phi <= fnum(study.settings.get("low_phi_limit", "2"))
        key = (r.protocol, r.integrator, "<= " + study.settings.get("low_phi_limit", "2") if low else
               "> " + study.settings.get("low_phi_limit", "2"), fnum(r.row["periods"]))
        cells.setdefault(key, []).append((per, r))
    for (p, i, band, periods), v in sorted(cells.items()):
        per = [x[0] for x in v]
        L.append(f"| `{p}` | {i} | {band} | {len(v)} | {g(periods)} | {g(sum(per) / len(per), 3)} "
                 f"({g(min(per), 3)} - {g(max(per), 3)}) |")
    if study.compare:
        pairs = []
        for r in study.runs:
            if r.integrator != study.compare:
                continue
            twin = [m for m in study.runs if m.integrator == study.main and m.protocol == r.protocol
                    and m.phi == r.phi and m.replica == r.replica]
            if twin:
                pairs.append(fnum(r.row["wall_s"]) / fnum(twin[0].row["wall_s"]))
        if pairs:
            L.append("")
            L.append(f"Fixed against adaptive in cost: over the {len(pairs)} replicas of the comparison ensemble, "
                     f"wall time of `{study.compare}` / wall time of `{study.main}` for the same replica: mean "
                     f"{g(sum(pairs) / len(pairs), 3)} (min {g(min(pairs), 3)}, max {g(max(pairs), 3)}). The two "
                     "ensembles may have run in different invocations of the study, with different loads on a "
                     "shared machine (invocations.csv): a rough ratio.")
    L.append("")
    return L


def causes_section(study, bonds, claim1_facts):
    L = []
    L.append("## Causes of the differences\n")
    L.append("What the runs show, measured (main integrator; replica means with 95 % intervals). Largest drop: "
             "the largest fall of the replica-mean N/N0 by bonds between two samples; before fit: share of the "
             f"initial bonds' first ruptures before t* = {g(study.fit_from)}, where the paper's fit window opens.\n")
    L.append("Distinct sequences: how many replicas have a bond-event sequence (pairs and kinds, in order) of "
             "their own; as the lattice: how many have the same sequence as the lattice run at that phi.\n")
    L.append("| protocol | phi | largest drop of N/N0 (bonds) | N/N0 at t* = fit start | before fit | "
             "bed COM / d at t* = 0 | min (t*) | at end | mean KE / (4 pi d^2 gamma) at end | "
             "distinct sequences | as the lattice |")
    L.append("|" + " --- |" * 11)
    facts = {}
    for p in study.protocols:
        for phi in study.phis(p):
            fact = facts[(p, phi)] = cause_facts(study, p, phi)
            drop_text = (f"{g(fact['drop'])}: {g(fact['level_before'])} → {g(fact['level_after'])} at t* = "
                         f"{g(fact['t_before'])} .. {g(fact['t_drop'])}" if fact["drop"] is not None
                         else "n/a (one sample)")
            as_lattice = f"{fact['as_lattice']}/{fact['replicas']}" if fact["as_lattice"] is not None else ""
            L.append(f"| `{p}` | {g(phi)} | {drop_text} | {g(fact['at_fit'])} | "
                     f"{g(bonds[(p, phi)]['before_fit'])} | {g(fact['com0'])} | {g(fact['com_min'])} "
                     f"({g(fact['t_com_min'])}) | {ci(*fact['com_end'])} | {ci(*fact['ke_end'])} | "
                     f"{fact['distinct']}/{fact['replicas']} | {as_lattice} |")
    L.append("")
    for p in study.protocols:
        sentences = []
        bp = breakup_phis(study, p)
        early = [phi for phi in bp if finite(facts[(p, phi)]["t_drop"])
                 and facts[(p, phi)]["t_drop"] <= study.fit_from + 1e-9 and facts[(p, phi)]["drop"] > 0]
        zero = [phi for phi in bp if study.kin(p, phi, "bonds") is not None
                and fnum(study.kin(p, phi, "bonds")["pooled_k_d"]) == 0.0]
        if bp:
            sentences.append(f"at {len(early)} of the {len(bp)} values of phi >= {g(BREAKUP_PHI)} the largest "
                             f"drop of N/N0 ends by t* = {g(study.fit_from)}, before the fit window opens")
            sentences.append(f"the pooled k_d by bonds is exactly 0 (N/N0 constant in the window) at "
                             f"{len(zero)} of them" + (f" (phi = {', '.join(g(x) for x in zero)})" if zero else ""))
            rising = [phi for phi in bp if facts[(p, phi)]["com_end"][0] > facts[(p, phi)]["com0"] + 1.0]
            sentences.append(f"the bed's COM ends more than 1 d above its start at {len(rising)} of them")
            # Still in its first flight when the run ends: the COM's highest value is at the last
            # sample in every replica. The ballistic flight time 2 U0 / g, U0 = sqrt(phi pi d^2 gamma / m)
            # (the wall's top speed), says how long that flight lasts.
            in_flight = [phi for phi in bp
                         if all(float(np.argmax(r.com)) == len(r.com) - 1 for r in study.group(p, phi))]
            if in_flight:
                scale = math.pi * study.d ** 2 * fnum(study.settings.get("surface_energy_j_per_m2")) / fnum(
                    study.settings.get("particle_mass_kg"))
                flights = [2.0 * math.sqrt(phi * scale) / 9.81 / study.period for phi in in_flight]
                sentences.append(f"at {len(in_flight)} of them (phi = {', '.join(g(x) for x in in_flight)}) the "
                                 "bed's COM is highest at the last sample in every replica: the run ends during the "
                                 "bed's first flight, before it lands again (ballistic estimate 2 U0 / g = "
                                 f"{g(min(flights), 2)} to {g(max(flights), 2)} periods), so no second impact is in "
                                 "the data")
        many = [phi for phi in study.phis(p) if len(study.group(p, phi)) > 1]
        if many:
            same_all = [phi for phi in many if facts[(p, phi)]["distinct"] == 1]
            sentences.append(f"its replicas share one bond-event sequence at {len(same_all)} of the "
                             f"{len(many)} values of phi with several replicas"
                             + (f" (phi = {', '.join(g(x) for x in same_all)}): there the replicas do not "
                                "sample different outcomes, and their intervals have zero width" if same_all
                                else ""))
        if p in claim1_facts:
            c1 = claim1_facts[p]
            sentences.append(f"at phi = 0.01 the bed's COM goes from {g(c1['com0'])} d to a minimum of "
                             f"{g(c1['cmin'])} d at t* = {g(c1['tmin'])}")
        if sentences:
            L.append(f"- `{p}`: " + "; ".join(sentences) + ".")
    if len(study.protocols) > 1:
        finals = []
        for p in study.protocols:
            bp = breakup_phis(study, p)
            if bp:
                finals.append((np.mean([facts[(p, phi)]["final"] for phi in bp]), p))
        if len(finals) > 1:
            L.append("- Mean over phi >= " + g(BREAKUP_PHI) + " of the final N/N0 by bonds: " + ", ".join(
                f"`{p}` {g(v)}" for v, p in sorted(finals)) + " (the lower, the more complete the break-up).")
    L.append("\nThe physics behind the lattice protocol's behaviour (the first shock decides the run; the bed "
             "then flies as a block) is discussed in docs/physics.md, \"Breakage kinetics on the paper's "
             "scene\".\n")
    return L


def figures_section(study, statistics, figures, out_arg, docs_arg):
    L = []
    L.append("## Figures\n")
    for name in figures.names:
        stem = name.rsplit(".", 1)[0]
        kind = next((k for k in FIGURE_KINDS if stem == k or stem.startswith(k + "_")), None)
        what = FIGURE_KINDS[kind].format(compare=study.compare or "comparison", main=study.main) if kind else ""
        note = figures.notes.get(name)
        L.append(f"- [`figures/{name}`](figures/{name}): {what}"
                 + (f" ({note})" if note else "") + ".")
    for name, why in figures.skipped:
        L.append(f"- `figures/{name}`: not drawn: {why}.")
    L.append("\n## Files\n")
    L.append("Written by this script into the study folder: `bond_stats.csv`, `bond_survival.csv`, "
             "`event_rates.csv`, `bottom_first.csv`" + (", `integrator_comparison.csv`" if statistics.comparison else "")
             + ". The study's own files (kinetics.csv, replica_fits.csv, mean_series.csv, phi_fits.csv, "
             "runs/) are described in docs/breakage.md.\n")
    L.append(f"This file was generated by `tools/report_breakage.py {out_arg} {docs_arg}`; do not edit it by "
             "hand.\n")
    return L
