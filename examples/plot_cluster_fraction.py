#!/usr/bin/env python3
"""The agglomerate's breakage: N/N0 by both criteria and the bond count against t*.

    examples/plot_cluster_fraction.py RUN.h5 OUT.png

Plots the largest cluster of agglomerate particles over N0, connected by JKR bonds
(/series/cluster_fraction_bonds) and by geometric contact (cluster_fraction_contacts, the
paper's criterion), and on a second axis the number of JKR bonds (bond_count), against
t* = t / T. Writes OUT.png: 1200 x 800 pixels. Reads the file with python/dem_h5.
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import dem_h5  # noqa: E402


def main(run_path, out_path):
    with dem_h5.open_run(run_path) as run:
        df = run.series()
        n0, complete = run.n0, run.complete
    fig, ax = plt.subplots(figsize=(6, 4), dpi=200, layout="constrained")
    ax.plot(df["t_star"], df["cluster_fraction_bonds"], label="bonded (JKR bonds)")
    ax.plot(df["t_star"], df["cluster_fraction_contacts"], "--", label="in contact (r <= d)")
    ax.set_xlabel("t* = t / T")
    ax.set_ylabel(f"largest cluster N / N0 (N0 = {n0})")
    ax.set_ylim(0, 1.05)
    bonds = ax.twinx()
    bonds.plot(df["t_star"], df["bond_count"], color="grey", lw=0.8, label="bonds")
    bonds.set_ylabel("JKR bonds")
    lines = ax.get_legend_handles_labels()[0] + bonds.get_legend_handles_labels()[0]
    ax.legend(lines, [line.get_label() for line in lines], loc="lower left", fontsize="small")
    ax.set_title(os.path.basename(run_path) + ("" if complete else " (incomplete run)"), fontsize="small")
    fig.savefig(out_path)
    print(f"{out_path}: {len(df)} samples, N/N0 by bonds {df['cluster_fraction_bonds'].iloc[-1]:.3f} "
          f"and by contact {df['cluster_fraction_contacts'].iloc[-1]:.3f} at t* = {df['t_star'].iloc[-1]:.4g}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
