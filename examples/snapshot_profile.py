#!/usr/bin/env python3
"""The bed's packing fraction and granular temperature along z from one snapshot.

    examples/snapshot_profile.py RUN.h5 OUT.png [T]

Takes the snapshot nearest the time T (s; default: the last snapshot) with
run.snapshot(t=T), cuts the domain into horizontal slabs one reference diameter d thick,
and plots per slab the packing fraction (the volume of the spheres inside the slab, each
sphere split exactly between the slabs it crosses, over the slab's volume x_length *
y_length * d) and the granular temperature (1/3) <|v - <v>_slab|^2> of the particles
whose centres lie in it, in (mm/s)^2. The diameters come from the snapshot's
`diameter` dataset if it has one, else from the scene's materials and `type`. Writes
OUT.png: 1200 x 800 pixels. The run must have snapshots (output.snapshot_interval).
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import dem_h5  # noqa: E402


def diameters(run, snap):
    if "diameter" in snap:
        return snap["diameter"]
    by_type = np.array([m["diameter"] for m in run.scene["materials"].values()])
    return by_type[snap["type"]]


def volume_below(edges, z, radius):
    """Volume (m^3) of each sphere below each plane z = edge: rows particles, columns edges."""
    u = np.clip(edges[None, :] - z[:, None], -radius[:, None], radius[:, None])
    r = radius[:, None]
    return np.pi * (r**2 * u - u**3 / 3 + 2 * r**3 / 3)


def profiles(z, velocity, diameter, d, area):
    """Slab centres (m), packing fraction and granular temperature (m^2/s^2) per slab.

    A sphere's volume is split exactly between the slabs it crosses (spherical caps), so
    that a layer of particles lying across a slab boundary is not counted in one slab."""
    edges = np.arange(np.floor((z - diameter / 2).min() / d), np.ceil((z + diameter / 2).max() / d) + 1) * d
    fraction = np.diff(volume_below(edges, z, diameter / 2).sum(axis=0)) / (area * d)
    slab = np.clip(np.searchsorted(edges, z, side="right") - 1, 0, len(edges) - 2)
    temperature = np.full(len(edges) - 1, np.nan)
    for k in np.unique(slab):
        v = velocity[slab == k]
        if len(v) >= 2:  # a fluctuation needs two particles
            temperature[k] = np.mean(np.sum((v - v.mean(axis=0)) ** 2, axis=1)) / 3
    return (edges[:-1] + edges[1:]) / 2, fraction, temperature


def main(run_path, out_path, t=None):
    with dem_h5.open_run(run_path) as run:
        snap = run.snapshot(t=t)
        d, domain = run.d, run.scene["domain"]
        z, fraction, temperature = profiles(snap.position[:, 2], snap.velocity, diameters(run, snap), d,
                                            domain["x_length"] * domain["y_length"])
        title = (f"{os.path.basename(run_path)}: snapshot {snap.name}, "
                 f"t = {snap.t:.6g} s (t* = {snap.t / run.period:.4g})")
    fig, (left, right) = plt.subplots(1, 2, sharey=True, figsize=(6, 4), dpi=200, layout="constrained")
    left.plot(fraction, z / d, drawstyle="steps-mid")
    left.set_xlabel("packing fraction")
    left.set_ylabel("z / d")
    right.plot(temperature * 1e6, z / d, ".-")  # m^2/s^2 to (mm/s)^2
    right.set_xlabel("granular temperature ((mm/s)$^2$)")
    fig.suptitle(title, fontsize="small")
    fig.savefig(out_path)
    print(f"{out_path}: {title}; {len(z)} slabs, packing fraction up to {np.max(fraction):.3f}")


if __name__ == "__main__":
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2], float(sys.argv[3]) if len(sys.argv) == 4 else None)
