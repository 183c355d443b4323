#!/usr/bin/env python3
"""The state error at the agglomerate's sites against a finer run, and the bed's (docs/performance.md,
"Multirate at the finest fixed accuracy, seventh round"): how much of the multirate's error at the
agglomerate the bed's own velocity-Verlet error already holds. Reads the latest checkpoint of each
`dem run` file (positions, velocities by particle id); the sites are the particles whose lattice site
(the paper's 16^3 lattice, ids x fastest) lies within 2 d of the centre (8.5, 8.5, 8.5) d, as the
paper scene's agglomerate; the files of the paper scene and of paper_no_cohesion.toml have the same.

  /usr/bin/python3 tools/agglomerate_state_error.py REFERENCE.h5 RUN.h5 [RUN.h5 ...]
"""
import sys

import h5py
import numpy as np

D = 1e-4  # m, the paper's diameter and lattice spacing
N_SIDE = 16


def state(path):
    with h5py.File(path, "r") as f:
        slots = f["checkpoint"]
        system = slots[str(slots.attrs["latest"])]["system"]
        order = np.argsort(system["id"][:])
        return system.attrs["time"], system["position"][:][order], system["velocity"][:][order]


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    t_ref, x_ref, v_ref = state(sys.argv[1])
    k = np.arange(len(x_ref))
    site = np.stack([k % N_SIDE + 0.5, (k // N_SIDE) % N_SIDE + 0.5, k // (N_SIDE * N_SIDE) + 0.5], axis=1) * D
    agglomerate = np.linalg.norm(site - 8.5 * D, axis=1) <= 2.0 * D + 1e-12
    print(f"reference {sys.argv[1]} at t = {t_ref:.6e} s; {agglomerate.sum()} agglomerate sites of {len(k)}")
    for path in sys.argv[2:]:
        t, x, v = state(path)
        if t != t_ref:
            sys.exit(f"{path} ends at t = {t!r} s, the reference at {t_ref!r} s")
        dx = np.abs(x[agglomerate] - x_ref[agglomerate]).max()
        dv = np.abs(v[agglomerate] - v_ref[agglomerate]).max()
        dv_bed = np.abs(v[~agglomerate] - v_ref[~agglomerate]).max()
        print(f"{path}: agglomerate sites max |dx| {dx:.3e} m, max |dv| {dv:.3e} m/s; the others max |dv| {dv_bed:.3e} m/s")


if __name__ == "__main__":
    main()
