"""Renders a run's agglomerate in ParaView from its XDMF sidecar (docs/visualisation.md).

    pvpython --force-offscreen-rendering tools/render_snapshot.py RUN.xdmf \
        [--snapshots FIRST LAST] [--out docs/figures/paraview_agglomerate.png]

Two views (mostly along +y, z up) of the same run side by side, at two snapshots (indices
into the run's snapshots; default the first and the last): the agglomerate's particles as
spheres coloured by bond_count, its JKR bonds as white tubes, and the bed particles within
4 d of the agglomerate's centre and behind it as faint grey spheres. The spheres are
drawn at 0.6 d (not d, at which touching spheres would hide the bonds between them).
Each view is centred on the agglomerate's mean position at its time, read with h5py from
the run file the sidecar names.
"""
import argparse
import os
import re

import h5py
import numpy as np
from paraview import simple

AGGLOMERATE_SPHERE = 0.6  # sphere diameter drawn, in d: touching spheres would hide the bonds
BED_RADIUS = 4.0          # bed particles drawn within this many d of the agglomerate's centre
# From the camera to the agglomerate: mostly along +y, a little from -x and from above, so
# that the lattice's rows do not hide one another.
VIEW_DIRECTION = np.array([0.35, 1.0, -0.3]) / np.linalg.norm([0.35, 1.0, -0.3])


def run_file_of(xdmf):
    reference = re.search(r">([^<>:]+):/snapshots/", open(xdmf).read()).group(1)
    return os.path.join(os.path.dirname(xdmf), reference)


def agglomerate_state(h5, index):
    """Time, mean position of the agglomerate, its bond count, the reference diameter d."""
    with h5py.File(h5, "r") as f:
        name, snap = sorted(f["snapshots"].items())[index]
        n0 = int(f.attrs["n0"])
        bed_type = int(np.bincount(snap["type"][:]).argmax())  # the bed is the most numerous material
        members = snap["type"][:] != bed_type
        if members.sum() != n0:
            raise SystemExit(f"render_snapshot: {h5}: {members.sum()} particles not of the bed's material, n0 = {n0}")
        return (float(snap.attrs["t"]), snap["position"][:][members].mean(axis=0), len(snap["bonds"]),
                float(f.attrs["d"]), float(f.attrs["frequency"]), bed_type)


def vertices(source):
    """The particles alone: a threshold of the bond block keeps all its points, which a
    Point Gaussian representation would draw."""
    return simple.ExtractCellsByType(Input=source, CellTypes=["Polyvertex", "Vertex"])


def view_at(reader, t, centre, bonds, d, frequency, bed_type):
    view = simple.CreateRenderView()
    view.OrientationAxesVisibility = 0
    view.Background = [0.12, 0.12, 0.14]
    try:  # ParaView 5.10+: the background is the palette's unless told otherwise
        view.UseColorPaletteForBackground = 0
    except AttributeError:
        pass
    view.ViewTime = t
    agglomerate = simple.Threshold(Input=reader, Scalars=["POINTS", "type"])
    agglomerate.LowerThreshold, agglomerate.UpperThreshold = bed_type + 0.5, 1e9
    agglomerate.AllScalars = 1  # a bond line is kept when both its ends are agglomerate particles
    bed = simple.Threshold(Input=reader, Scalars=["POINTS", "type"])
    bed.LowerThreshold, bed.UpperThreshold = bed_type - 0.5, bed_type + 0.5
    near = simple.Clip(Input=vertices(bed), ClipType="Sphere")
    near.ClipType.Center = list(centre)
    near.ClipType.Radius = BED_RADIUS * d
    near.Invert = 1
    behind = simple.Clip(Input=near, ClipType="Plane")  # none between the camera and the agglomerate
    behind.ClipType.Origin = list(centre + 2.5 * d * VIEW_DIRECTION)
    behind.ClipType.Normal = list(VIEW_DIRECTION)
    behind.Invert = 0

    spheres = simple.Show(vertices(agglomerate), view)
    spheres.SetRepresentationType("Point Gaussian")
    spheres.ShaderPreset = "Sphere"
    spheres.GaussianRadius = 0.5 * AGGLOMERATE_SPHERE * d
    simple.ColorBy(spheres, ("POINTS", "bond_count"))
    lut = simple.GetColorTransferFunction("bond_count")
    lut.ApplyPreset("Viridis (matplotlib)", True)
    lut.RescaleTransferFunction(0.0, 6.0)  # six neighbours at most on the simple cubic lattice
    lut.Discretize, lut.NumberOfTableValues = 1, 7
    bar = simple.GetScalarBar(lut, view)
    bar.Title, bar.ComponentTitle = "bond_count", ""
    bar.AutomaticLabelFormat, bar.LabelFormat, bar.RangeLabelFormat = 0, "%.0f", "%.0f"
    bar.Visibility = 1

    lines = simple.ExtractCellsByType(Input=agglomerate, CellTypes=["Polyline", "Line"])
    tubes = simple.Show(lines, view)
    tubes.SetRepresentationType("Wireframe")
    tubes.ColorArrayName = ["POINTS", ""]
    tubes.AmbientColor = tubes.DiffuseColor = [1.0, 1.0, 1.0]
    tubes.LineWidth = 5.0
    tubes.RenderLinesAsTubes = 1

    grains = simple.Show(behind, view)
    grains.SetRepresentationType("Point Gaussian")
    grains.ShaderPreset = "Sphere"
    grains.GaussianRadius = 0.5 * AGGLOMERATE_SPHERE * d
    grains.ColorArrayName = ["POINTS", ""]
    grains.AmbientColor = grains.DiffuseColor = [0.7, 0.7, 0.7]
    grains.Opacity = 0.15

    label = simple.Text(Text=f"t* = {t * frequency:.2f}   {bonds} JKR bonds")
    text = simple.Show(label, view)
    text.WindowLocation, text.FontSize = "Upper Center", 28

    view.CameraPosition = list(centre - 40 * d * VIEW_DIRECTION)
    view.CameraFocalPoint = list(centre)
    view.CameraViewUp = [0, 0, 1]
    view.CameraParallelProjection = 1
    view.CameraParallelScale = 3.2 * d
    return view


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("xdmf")
    parser.add_argument("--snapshots", nargs=2, type=int, default=[0, -1], metavar=("FIRST", "LAST"))
    parser.add_argument("--out", default="docs/figures/paraview_agglomerate.png")
    parser.add_argument("--size", nargs=2, type=int, default=[1600, 800])
    args = parser.parse_args()
    xdmf = os.path.abspath(args.xdmf)  # XDMF 3 resolves the .h5 against the folder of the path given
    h5 = run_file_of(xdmf)
    reader = simple.OpenDataFile(xdmf)
    layout = simple.CreateLayout("agglomerate")
    views = [view_at(reader, *agglomerate_state(h5, k)) for k in args.snapshots]
    layout.SplitHorizontal(0, 0.5)
    for cell, view in zip([1, 2], views):
        simple.AssignViewToLayout(view=view, layout=layout, hint=cell)
    simple.SaveScreenshot(args.out, layout, ImageResolution=args.size)
    print(f"render_snapshot: {xdmf} snapshots {args.snapshots} -> {args.out}")


if __name__ == "__main__":
    main()
