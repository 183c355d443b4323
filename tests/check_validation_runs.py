#!/usr/bin/env python3
"""Checks the output of the validation scenes of data/scenes/, read with h5py.

usage: check_validation_runs.py CASE FILE.h5    (CASE: binary_collision | jkr_head_on | wall_bounce)
Each check states its tolerance and why.
"""
import math
import sys
import tomllib

import h5py
import numpy as np


def binary_collision(f):
    # The kinetic energy after the contact is e^2 of the initial one. The bound on
    # e at dt = t_c/50 is 0.1%, i.e. 0.2% on e^2.
    ke = f["series/kinetic_energy"][:]
    ratio = ke[-1] / ke[0]
    assert f["series/contacts"][-1] == 0, "still in contact at the end"
    assert abs(ratio - 0.81) <= 2e-3 * 0.81, f"KE ratio {ratio}, expected e^2 = 0.81"
    return f"KE after / before = {ratio:.6f} (e = {math.sqrt(ratio):.6f})"


def jkr_head_on(f):
    # Pair (0, 1) at 0.98 of the sticking velocity sticks; pair (2, 3) at 1.02 separates.
    i, j, kind = f["events/i"][:], f["events/j"][:], f["events/kind"][:]
    a = [int(k) for k, p, q in zip(kind, i, j) if (p, q) == (0, 1)]
    b = [int(k) for k, p, q in zip(kind, i, j) if (p, q) == (2, 3)]
    assert a == [0], f"pair A events {a}, expected one formation"
    assert b == [0, 1], f"pair B events {b}, expected formation then rupture"
    assert f["series/bond_count"][-1] == 1
    return "pair A (0.98 v_stick) stays bonded; pair B (1.02 v_stick) forms and ruptures"


def wall_bounce(f):
    # Energy KE + m g z at every sample out of contact stays within 5e-3 of the bounce
    # energy m g h (h = 0.1 d), the bound of the in-process test over 100 bounces.
    scene = tomllib.loads(f.attrs["scene"])
    mat = scene["materials"]["bed"]
    d = mat["diameter"]
    m = mat["density"] * math.pi * d**3 / 6.0
    g = scene["gravity"]["acceleration"]
    z = f["series/com_z_over_d"][:] * d
    ke = f["series/kinetic_energy"][:]
    free = f["series/contacts"][:] == 0
    e = ke + m * g * z
    scale = m * g * 0.1 * d
    worst = np.max(np.abs(e[free] - e[0])) / scale
    assert free.sum() > 100, free.sum()
    assert worst < 5e-3, f"energy error {worst}"
    return f"worst energy error {worst:.3e} of m g h over {free.sum()} samples"


def main(case, path):
    with h5py.File(path, "r") as f:
        assert int(f.attrs["complete"]) == 1
        print(f"{case}: {globals()[case](f)}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
