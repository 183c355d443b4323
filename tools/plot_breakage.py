#!/usr/bin/env python3
"""Plots the files `dem study breakage` writes (breakage_series.csv, breakage_fits.csv) as
the paper's figures: (a) the agglomerate's mean kinetic energy over 4 pi d^2 gamma against
t* (Fig. 2), (b) N/N0 against t* on a log scale with the fitted first-order lines (Fig. 6,
for every phi; solid: by bonds, dashed: by contacts), (c) k_d against phi on a log scale
with the fit ln k_d = a + b phi (Fig. 7).

usage: plot_breakage.py REPORT_DIR PNG
"""
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def main(report_dir, png_path):
    series = read(os.path.join(report_dir, "breakage_series.csv"))
    fits = read(os.path.join(report_dir, "breakage_fits.csv"))
    phis = sorted({float(r["phi"]) for r in series})
    colors = plt.cm.viridis([i / max(1, len(phis) - 1) for i in range(len(phis))])
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(16, 4.5))
    for phi, color in zip(phis, colors):
        rows = [r for r in series if float(r["phi"]) == phi]
        t = [float(r["t_star"]) for r in rows]
        a.plot(t, [float(r["ke_agglomerate_over_surface"]) for r in rows], color=color, label=f"phi = {phi:g}")
        b.plot(t, [float(r["cluster_fraction_bonds"]) for r in rows], color=color, label=f"phi = {phi:g}")
        b.plot(t, [float(r["cluster_fraction_contacts"]) for r in rows], color=color, ls="--", lw=0.8)
        for fit in fits:
            if float(fit["phi"]) != phi or fit["valid"] != "1" or fit["criterion"] != "bonds":
                continue
            t0, t1 = float(fit["t_star_first"]), float(fit["t_star_last"])
            k, c0 = float(fit["k_d"]), float(fit["intercept"])
            b.plot([t0, t1], [math.exp(c0 - k * t0), math.exp(c0 - k * t1)], color="black", lw=0.8, ls=":")
    a.set(xlabel="t* = t / T", ylabel="KE of agglomerate particles / (4 pi d^2 gamma)",
          title="(a) agglomerate kinetic energy (paper Fig. 2)")
    a.legend(fontsize=7)
    b.set(xlabel="t* = t / T", ylabel="N / N0", yscale="log",
          title="(b) largest cluster: bonds (solid), contacts (dashed), fits (dotted)")
    for criterion, marker in (("bonds", "o"), ("contacts", "s")):
        pts = [(float(f["phi"]), float(f["k_d"])) for f in fits
               if f["criterion"] == criterion and f["valid"] == "1" and float(f["k_d"]) > 0.0]
        if pts:
            c.plot(*zip(*pts), marker=marker, ls="none", label=f"k_d by {criterion}")
        if len(pts) >= 2:
            n = len(pts)
            mx = sum(p for p, _ in pts) / n
            my = sum(math.log(k) for _, k in pts) / n
            sxx = sum((p - mx) ** 2 for p, _ in pts)
            if sxx > 0:
                slope = sum((p - mx) * (math.log(k) - my) for p, k in pts) / sxx
                xs = [min(p for p, _ in pts), max(p for p, _ in pts)]
                c.plot(xs, [math.exp(my + slope * (x - mx)) for x in xs], ls="--",
                       label=f"ln k_d fit by {criterion}: slope {slope:.3g}")
    c.set(xlabel="phi", ylabel="k_d", title="(c) rate constant against phi (paper Fig. 7)")
    if c.lines:
        c.set_yscale("log")
        c.legend(fontsize=7)
    else:
        c.text(0.5, 0.5, "no positive k_d: no first-order breakage\nin the fit window", ha="center",
               va="center", transform=c.transAxes)
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
