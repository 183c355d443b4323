"""Opens a run's XDMF sidecar in ParaView (pvpython) and checks it against the run file.

    pvpython --force-offscreen-rendering tests/pv_check_xdmf.py RUN.xdmf [--snapshots K]

The run file is read with h5py (the .h5 the sidecar names). With each of ParaView's three
XDMF readers (Xdmf3ReaderS, the one OpenDataFile picks; Xdmf3ReaderT; XDMFReader, XDMF 2)
it checks, for every time step:
- the number of time steps is the number of snapshots in the file (and K, if given), and
  the step times are the snapshots' t (exact: the sidecar writes them with 17 digits);
- the particle block has N points and N vertex cells, positions equal to the file's
  (exact: ParaView reads the same doubles) and the point arrays velocity, type, diameter,
  kinetic_energy and bond_count, equal to the file's datasets (in the bond block too);
- the bond block has as many line cells as /series/bond_count says at the snapshot's time
  (the run's own count, from its bond network at that sample), each cell joining the two
  particles of a row of the snapshot's bonds dataset, and those rows are the bond network
  that /events replayed up to the snapshot's time gives.
Exit status 0 if all hold, 1 otherwise (the first failure is printed).
"""
import os
import re
import sys

import h5py
import numpy as np
from paraview import servermanager
from paraview import simple
from vtk.util.numpy_support import vtk_to_numpy

VTK_VERTEX, VTK_POLY_VERTEX, VTK_LINE, VTK_POLY_LINE = 1, 2, 3, 4
ARRAYS = ["velocity", "type", "diameter", "kinetic_energy", "bond_count"]


def fail(message):
    print("pv_check_xdmf: FAIL:", message)
    sys.exit(1)


def leaves(data):
    """The leaf datasets of a multiblock, in order (particles, then bonds)."""
    out = []
    it = data.NewIterator()
    it.SkipEmptyNodesOff()
    it.InitTraversal()
    while not it.IsDoneWithTraversal():
        out.append(it.GetCurrentDataObject())
        it.GoToNextItem()
    return out


def cells_of(grid):
    types = np.array([grid.GetCellType(c) for c in range(grid.GetNumberOfCells())], dtype=int)
    return types


def check_reader(name, reader, run, snapshots):
    times = list(reader.TimestepValues) if len(snapshots) > 1 else [snapshots[0][1].attrs["t"]]
    if len(times) != len(snapshots):
        fail(f"{name}: {len(times)} time steps, the file has {len(snapshots)} snapshots")
    series_t = run["series/t"][:]
    series_bonds = run["series/bond_count"][:] if "bond_count" in run["series"] else None
    n = int(run.attrs["n_particles"])
    events_t = run["events/t"][:]
    events = np.array([run["events/i"][:], run["events/j"][:], run["events/kind"][:]])
    for t, (group, snap) in zip(times, snapshots):
        if t != snap.attrs["t"]:
            fail(f"{name}: time step {t!r} for snapshot {group} at t = {snap.attrs['t']!r}")
        reader.UpdatePipeline(t)
        blocks = leaves(servermanager.Fetch(reader))
        if len(blocks) != 2:
            fail(f"{name}: t = {t}: {len(blocks)} blocks, expected particles and bonds")
        particles, bonds = blocks
        if particles.GetNumberOfPoints() != n:
            fail(f"{name}: t = {t}: {particles.GetNumberOfPoints()} points, the file has {n} particles")
        types = cells_of(particles)
        # One cell per particle, of one point (the XDMF 3 readers make poly-vertices).
        one_point = all(particles.GetCell(c).GetNumberOfPoints() == 1 for c in range(len(types)))
        if len(types) != n or not np.isin(types, [VTK_VERTEX, VTK_POLY_VERTEX]).all() or not one_point:
            fail(f"{name}: t = {t}: particle block has {len(types)} cells, not {n} vertices")
        position = vtk_to_numpy(particles.GetPoints().GetData())
        if not np.array_equal(position, snap["position"][:]):
            fail(f"{name}: t = {t}: positions differ from {group}/position")
        for block, grid in [("particle", particles), ("bond", bonds)]:
            for a in ARRAYS:
                array = grid.GetPointData().GetArray(a)
                if array is None:
                    fail(f"{name}: t = {t}: no point array {a} in the {block} block")
                if not np.array_equal(vtk_to_numpy(array), snap[a][:], equal_nan=a == "kinetic_energy"):
                    fail(f"{name}: t = {t}: {block} block's point array {a} differs from {group}/{a}")
        rows = snap["bonds"][:]
        sample = np.flatnonzero(series_t == snap.attrs["t"])
        if len(sample) != 1:
            fail(f"{name}: no /series sample at the snapshot time {snap.attrs['t']!r}")
        expected = 0 if series_bonds is None else int(series_bonds[sample[0]])
        if bonds.GetNumberOfCells() != expected or len(rows) != expected:
            fail(f"{name}: t = {t}: {bonds.GetNumberOfCells()} bond lines and {len(rows)} rows in {group}/bonds, "
                 f"/series/bond_count says {expected}")
        # The network replayed from /events up to the snapshot: the same pairs as the rows.
        replayed = set()
        for i, j, kind in zip(*events[:, events_t <= snap.attrs["t"]]):
            (replayed.add if kind == 0 else replayed.discard)((int(i), int(j)))
        if replayed != {(int(i), int(j)) for i, j in rows}:
            fail(f"{name}: t = {t}: {group}/bonds is not the network /events gives at that time")
        if expected > 0:
            two_points = all(bonds.GetCell(c).GetNumberOfPoints() == 2 for c in range(expected))
            if not np.isin(cells_of(bonds), [VTK_LINE, VTK_POLY_LINE]).all() or not two_points:
                fail(f"{name}: t = {t}: bond cells are not lines of two points")
            ends = np.array([[bonds.GetCell(c).GetPointId(0), bonds.GetCell(c).GetPointId(1)]
                             for c in range(bonds.GetNumberOfCells())])
            if not np.array_equal(ends, rows):
                fail(f"{name}: t = {t}: bond lines join other particles than {group}/bonds")
    return len(times)


def main():
    args = sys.argv[1:]
    expect = None
    if "--snapshots" in args:
        k = args.index("--snapshots")
        expect = int(args[k + 1])
        del args[k:k + 2]
    xdmf = os.path.abspath(args[0])  # Xdmf3 resolves the .h5 against the folder of the path as given
    text = open(xdmf).read()
    names = set(re.findall(r">([^<>:]+):/snapshots/", text))
    if len(names) != 1:
        fail(f"{xdmf} names {len(names)} files, expected the run file")
    reference = names.pop()
    if os.path.isabs(reference):
        fail(f"{xdmf} names the run file by an absolute path {reference}")
    h5 = os.path.join(os.path.dirname(os.path.abspath(xdmf)), reference)
    with h5py.File(h5, "r") as run:
        snapshots = sorted(run["snapshots"].items())
        if expect is not None and len(snapshots) != expect:
            fail(f"{h5} has {len(snapshots)} snapshots, expected {expect}")
        chosen = simple.OpenDataFile(xdmf)
        if chosen.GetXMLName() != "Xdmf3ReaderS":
            fail(f"ParaView opens {xdmf} with {chosen.GetXMLName()}, expected Xdmf3ReaderS")
        for name, reader in [("Xdmf3ReaderS", chosen), ("Xdmf3ReaderT", simple.Xdmf3ReaderT(FileName=[xdmf])),
                             ("XDMFReader", simple.XDMFReader(FileNames=[xdmf]))]:
            steps = check_reader(name, reader, run, snapshots)
            print(f"pv_check_xdmf: {name}: {steps} time steps, {run.attrs['n_particles']} points each, "
                  f"positions and arrays equal to the file's, bond lines = /series/bond_count")
    print("pv_check_xdmf: OK", xdmf)


if __name__ == "__main__":
    main()
