#!/usr/bin/env python3
"""Checks a short run of the paper's scene, read with h5py (issue 2, point 2).

usage: check_paper_run.py FILE.h5
Asserts: n_particles = 4096, n0 = 33, exactly 60 formation events at t = 0 (the lattice
agglomerate's nearest-neighbour bonds), the bed's centre of mass starts at 8.0 d (the
lattice's mean height, exactly (0.5 + 7.5) d; 1e-12 relative is round-off), every /series
dataset has the same length, and the file is marked complete.
"""
import sys

import h5py
import numpy as np


def main(path):
    with h5py.File(path, "r") as f:
        a = f.attrs
        assert int(a["n_particles"]) == 4096, a["n_particles"]
        assert int(a["n0"]) == 33, a["n0"]
        assert int(a["complete"]) == 1, "file not marked complete"
        assert "[particles.lattice]" in (a["scene"].decode() if isinstance(a["scene"], bytes) else str(a["scene"]))
        t = f["events/t"][:]
        kind = f["events/kind"][:]
        at_start = np.count_nonzero((t == 0.0) & (kind == 0))
        assert at_start == 60, f"{at_start} formation events at t = 0, expected 60"
        series = f["series"]
        lengths = {name: series[name].shape[0] for name in series}
        assert len(set(lengths.values())) == 1, f"series lengths differ: {lengths}"
        n = next(iter(lengths.values()))
        assert n >= 2, n
        com0 = series["com_z_over_d"][0]
        assert abs(com0 - 8.0) <= 1e-12 * 8.0, f"COM starts at {com0!r} d"
        assert series["t"][0] == 0.0
        assert series["cluster_fraction_bonds"][0] == 1.0
        assert series["bond_count"][0] == 60
        print(f"{path}: n_particles 4096, n0 33, {at_start} formation events at t = 0, "
              f"COM(0) = {com0:.15g} d, {len(lengths)} series of {n} samples, "
              f"{len(t)} events, bonds at end {int(series['bond_count'][-1])}")


if __name__ == "__main__":
    main(sys.argv[1])
