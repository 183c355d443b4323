#!/usr/bin/env python3
"""Plots docs/work_precision.csv (written by `dem study work-precision`): error against wall
time for each integrator, (a) the ARKODE problem set (rebound-velocity error) and (b) the
paper's bed (first-rupture-time error and event-state error).

usage: plot_work_precision.py CSV PNG
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STYLE = {"fixed": ("tab:blue", "o"), "multirate": ("tab:orange", "s"), "hybrid": ("tab:green", "^")}


def main(csv_path, png_path):
    rows = list(csv.DictReader(open(csv_path)))
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
    panels = [("a", "rebound_error", "(a) ARKODE set: max rebound-velocity error / v_in"),
              ("b", "first_rupture_error_s", "(b) paper bed: first-rupture-time error (s)"),
              ("b", "event_state_error", "(b) paper bed: event-state error (of the JKR range)")]
    for ax, (part, column, title) in zip(axes, panels):
        for kind, (color, marker) in STYLE.items():
            pts = [(float(r["seconds"]), float(r[column])) for r in rows
                   if r["part"] == part and r["integrator"] == kind and r[column] not in ("", "nan")]
            pts = [(t, e) for t, e in pts if e > 0.0]  # the reference run itself has no error to plot
            if pts:
                pts.sort()
                ax.loglog([p[0] for p in pts], [p[1] for p in pts], marker=marker, color=color, label=kind,
                          linestyle="-" if kind == "fixed" else "none")
        ax.set_xlabel("wall time (s)")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(png_path, dpi=120)
    print(f"wrote {png_path}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
