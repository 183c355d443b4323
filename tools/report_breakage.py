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
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from breakage_report import figures, statistics  # noqa: E402
from breakage_report.markdown import write_reproduction  # noqa: E402
from breakage_report.study_files import InputError, Study, read_invocations  # noqa: E402


def main(argv):
    if len(argv) not in (2, 3) or argv[1] in ("-h", "--help"):
        print(__doc__, file=sys.stderr)
        return 2
    out = argv[1]
    docs = argv[2] if len(argv) == 3 else "docs"
    try:
        study = Study(out, ke_onset=statistics.KE_ONSET, broken_tol=statistics.BROKEN_TOL,
                      snapshot_phi=figures.SNAPSHOT_PHI)
    except InputError as e:
        print(f"report_breakage.py: {e}", file=sys.stderr)
        return 2
    results = statistics.StudyStatistics(study)
    written = results.write_csvs(lambda name: os.path.join(out, name))
    drawn = figures.Figures(study, results, docs)
    drawn.draw_all()
    written += drawn.paths
    written.append(write_reproduction(study, results, drawn, read_invocations(out), out, docs))
    for p in written:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
