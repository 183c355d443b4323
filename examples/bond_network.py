#!/usr/bin/env python3
"""The bond network from the event log: clusters, degrees and the breakage events per bond.

    examples/bond_network.py RUN.h5 OUT.txt

At five times, from the start to the end of the run (t* = 0, 1/4, 1/2, 3/4 and 1 of its
length), reconstructs the bond network with run.bond_graph(t) and reports the number of
bonds, the cluster sizes (networkx connected components) and the degree histogram
(bonds per agglomerate particle); then, for every pair that ever was bonded, its formed
and ruptured events (run.events()). Writes the report to OUT.txt and prints it.
"""
import os
import sys
from collections import Counter

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import dem_h5  # noqa: E402


def network_report(run, t):
    graph = run.bond_graph(t)
    sizes = sorted((len(c) for c in run.clusters(t)), reverse=True)
    degrees = Counter(d for _, d in graph.degree())
    histogram = ", ".join(f"{k}: {degrees[k]}" for k in sorted(degrees))
    return [f"t = {t:.6g} s (t* = {t / run.period:.4g}): {graph.number_of_edges()} bonds, "
            f"{len(sizes)} clusters, sizes {sizes}",
            f"    degree histogram (bonds: particles): {histogram}"]


def events_per_bond(events):
    lines = ["pair         formed  ruptured  first formed (s)  last ruptured (s)"]
    for (i, j), e in events.groupby(["i", "j"], sort=True):
        formed, ruptured = e[e["kind"] == "formed"], e[e["kind"] == "ruptured"]
        last = f"{ruptured['t'].max():.6g}" if len(ruptured) else "-"
        first = f"{formed['t'].min():.6g}" if len(formed) else "-"
        lines.append(f"{i:5d}-{j:<5d}  {len(formed):6d}  {len(ruptured):8d}  {first:>16}  {last:>17}")
    return lines


def main(run_path, out_path):
    with dem_h5.open_run(run_path) as run:
        end = float(run.series()["t"].iloc[-1])
        events = run.events()
        lines = [f"{run_path}: N0 = {run.n0}, {len(events)} bond events "
                 f"({(events['kind'] == 'formed').sum()} formed, {(events['kind'] == 'ruptured').sum()} ruptured), "
                 f"run to t = {end:.6g} s" + ("" if run.complete else " (incomplete run)")]
        for fraction in (0, 0.25, 0.5, 0.75, 1):
            lines += network_report(run, fraction * end)
        lines += ["", "events per bond:"] + events_per_bond(events)
    text = "\n".join(lines) + "\n"
    with open(out_path, "w") as out:
        out.write(text)
    print(text, end="")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
