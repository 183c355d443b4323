"""End-to-end checks of the visualisation output (docs/visualisation.md), run by ctest.

    check_visualisation.py extxyz RUN.h5 OUTDIR      dem export --format extxyz, read back with ase
    check_visualisation.py lammps RUN.h5 OUTDIR      dem export --format lammps-dump, read back by LAMMPS
    check_visualisation.py xdmf RUN.h5 OUTDIR        dem export --format xdmf elsewhere, then in ParaView
    check_visualisation.py killed SCENE OUTDIR       kill -9 a run, its sidecar in ParaView; resume; again
    check_visualisation.py bad-input RUN.h5 OUTDIR   dem export refuses bad input: exit 2, a message, no file

The `dem` program is $DEM_EXE; pvpython is $DEM_PVPYTHON (default pvpython), lmp is
$DEM_LMP (default lmp). Exit status 0 if every check holds, 1 otherwise.
"""
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib

import h5py
import numpy as np

DEM = os.environ.get("DEM_EXE", "dem")
PVPYTHON = os.environ.get("DEM_PVPYTHON", "pvpython")
LMP = os.environ.get("DEM_LMP", "lmp")
HERE = os.path.dirname(os.path.abspath(__file__))


def fail(message):
    print("check_visualisation: FAIL:", message)
    sys.exit(1)


def run(args, expect=0):
    p = subprocess.run(args, capture_output=True, text=True)
    if p.returncode != expect:
        fail(f"{' '.join(args)}: exit status {p.returncode}, expected {expect}\n{p.stdout}{p.stderr}")
    return p


def snapshots_of(path):
    with h5py.File(path, "r") as f:
        return [(name, float(s.attrs["t"]), {k: s[k][:] for k in s}) for name, s in sorted(f["snapshots"].items())]


def pv_check(xdmf, *extra):
    p = run([PVPYTHON, "--force-offscreen-rendering", os.path.join(HERE, "pv_check_xdmf.py"), xdmf, *extra])
    print(p.stdout.strip())


def check_extxyz(h5, out):
    import ase.io
    xyz = os.path.join(out, "export.xyz")
    run([DEM, "export", h5, "--format", "extxyz", "--out", xyz])
    snaps = snapshots_of(h5)
    frames = ase.io.read(xyz, index=":")
    if len(frames) != len(snaps):
        fail(f"ase reads {len(frames)} frames from {xyz}, the file has {len(snaps)} snapshots")
    with h5py.File(h5, "r") as f:
        scene = f.attrs["scene"]
    for atoms, (name, t, s) in zip(frames, snaps):
        # Exact: dem writes the shortest decimal that reads back to the same double.
        if not np.array_equal(atoms.positions, s["position"]):
            fail(f"{xyz}: frame {name}: ase's positions differ from the file's")
        for column, dataset in [("velocity", "velocity"), ("diameter", "diameter"),
                                ("bond_count", "bond_count"), ("type", "type")]:
            if not np.array_equal(atoms.arrays[column], s[dataset]):
                fail(f"{xyz}: frame {name}: column {column} differs from {name}/{dataset}")
        # A rotating run's angular velocities (rad/s), exact; a frictionless run has no column.
        if "angular_velocity" in s:
            if not np.array_equal(atoms.arrays.get("angular_velocity"), s["angular_velocity"]):
                fail(f"{xyz}: frame {name}: column angular_velocity differs from {name}/angular_velocity")
        elif "angular_velocity" in atoms.arrays:
            fail(f"{xyz}: frame {name}: a column angular_velocity, but the snapshot has none")
        if atoms.info["Time"] != t:
            fail(f"{xyz}: frame {name}: Time={atoms.info['Time']!r}, the snapshot's t = {t!r}")
        if list(atoms.pbc) != [True, True, False]:
            fail(f"{xyz}: pbc {atoms.pbc}, expected T T F")
        lengths = atoms.cell.lengths()
        domain = tomllib.loads(scene)["domain"]
        if lengths[0] != domain["x_length"] or lengths[1] != domain["y_length"]:
            fail(f"{xyz}: Lattice {lengths[:2]} is not the scene's domain.x_length, domain.y_length")
    spin = ", angular_velocity" if "angular_velocity" in snaps[0][2] else ""
    print(f"check_visualisation: ase reads {len(frames)} frames of {len(frames[0])} particles from {xyz}: "
          f"positions, velocity, diameter, bond_count, type{spin} and Time equal to the file's")


def check_lammps(h5, out):
    dump = os.path.join(out, "export.lammpstrj")
    run([DEM, "export", h5, "--format", "lammps-dump", "--every", "2", "--out", dump])
    snaps = snapshots_of(h5)[::2]
    with h5py.File(h5, "r") as f:
        n_types = len(np.unique(np.concatenate([s["type"] for _, _, s in snaps])))
    for name, t, s in snaps:
        step = int(name)
        x = s["position"]
        spin = "angular_velocity" in s
        back = os.path.join(out, f"back_{name}.dump")
        with open(dump) as d:
            frame = d.read().split(f"ITEM: TIMESTEP\n{step}\n", 1)[1]
        box = frame.split("ITEM: BOX BOUNDS pp pp ff\n", 1)[1]
        bounds = [line.split() for line in box.splitlines()[:3]]
        # A box of the dump's own bounds, then the atoms of the dump's frame `step` read into it.
        script = "\n".join([
            "units si", "atom_style sphere", "boundary p p f",
            "region box block " + " ".join(v for b in bounds for v in b),
            f"create_box {max(n_types, int(s['type'].max()) + 1)} box",
            f"read_dump {dump} {step} x y z vx vy vz box yes add keep",
            f"write_dump all custom {back} id type x y z vx vy vz modify format float %.17g sort id", ""])
        lammps_in = os.path.join(out, f"in.{name}")
        with open(lammps_in, "w") as f:
            f.write(script)
        run([LMP, "-in", lammps_in, "-log", "none", "-screen", "none"])
        rows = np.loadtxt(back, skiprows=9)
        if len(rows) != len(x):
            fail(f"LAMMPS read {len(rows)} atoms of step {step} from {dump}, the snapshot has {len(x)}")
        if not np.array_equal(rows[:, 0], np.arange(1, len(x) + 1)) or \
                not np.array_equal(rows[:, 1], s["type"] + 1):
            fail(f"LAMMPS step {step}: ids or types are not particle id + 1, material + 1")
        # Exact where the particle is inside the periodic box; LAMMPS remaps the others into
        # it (x - L: one rounding, so within 1 ulp of L).
        lengths = np.array([float(bounds[0][1]), float(bounds[1][1])])
        inside = ((x[:, :2] >= 0) & (x[:, :2] < lengths)).all(axis=1)
        if not np.array_equal(rows[inside, 2:5], x[inside]) or not np.array_equal(rows[:, 5:8], s["velocity"]):
            fail(f"LAMMPS step {step}: positions or velocities differ from {name}")
        if spin:
            # omegax omegay omegaz: LAMMPS' names for the angular velocity (atom style sphere).
            # LAMMPS 29 Sep 2021's read_dump does not read them: compared as the dump's text.
            atoms = frame.split("ITEM: ATOMS ", 1)[1].splitlines()
            names = atoms[0].split()
            table = np.array([[float(v) for v in line.split()] for line in atoms[1:1 + len(x)]])
            if names[-3:] != ["omegax", "omegay", "omegaz"] or \
                    not np.array_equal(table[:, names.index("omegax"):], s["angular_velocity"]):
                fail(f"{dump}: step {step}: omegax omegay omegaz differ from {name}/angular_velocity")
        wrapped = np.mod(x[~inside, :2], lengths)
        if not np.allclose(rows[~inside, 2:4], wrapped, rtol=0, atol=np.spacing(lengths.max())):
            fail(f"LAMMPS step {step}: remapped positions differ from {name}")
        print(f"check_visualisation: LAMMPS read_dump of step {step} (t = {t:.6g} s): {len(x)} atoms, positions, "
              f"velocities{' and (as text) omegax omegay omegaz' if spin else ''} equal to the file's "
              f"({(~inside).sum()} remapped into the box)")


def check_xdmf_elsewhere(h5, out):
    folder = os.path.join(out, "elsewhere")
    os.makedirs(folder, exist_ok=True)
    xdmf = os.path.join(folder, "copy.xdmf")
    run([DEM, "export", h5, "--format", "xdmf", "--out", xdmf])
    with open(xdmf) as f:
        if f">{os.path.relpath(h5, folder)}:/snapshots/" not in f.read():
            fail(f"{xdmf} does not name {h5} relative to its folder")
    pv_check(xdmf, "--snapshots", str(len(snapshots_of(h5))))
    # The pair moved together still opens (relative reference).
    moved = os.path.join(out, "moved")
    for folder in (moved, moved + "_again"):  # an earlier run's (move would go inside it)
        shutil.rmtree(folder, ignore_errors=True)
    os.makedirs(moved)
    shutil.copy(h5, os.path.join(moved, "run.h5"))
    run([DEM, "export", os.path.join(moved, "run.h5"), "--format", "xdmf"])
    shutil.move(moved, moved + "_again")
    pv_check(os.path.join(moved + "_again", "run.xdmf"))


def sidecar_steps(xdmf):
    try:
        with open(xdmf) as f:
            return f.read().count("<Time ")
    except FileNotFoundError:
        return 0


def wait_until_readable(h5, timeout_s=60):
    """The writer process closes the file a few ms after the simulation is killed."""
    deadline = time.time() + timeout_s
    while True:
        try:
            with h5py.File(h5, "r"):
                return
        except OSError:
            if time.time() > deadline:
                fail(f"{h5} still locked {timeout_s} s after the kill")
            time.sleep(0.05)


def check_killed(scene, out):
    h5 = os.path.join(out, "killed.h5")
    xdmf = os.path.join(out, "killed.xdmf")
    for p in (h5, xdmf):
        if os.path.exists(p):
            os.remove(p)
    end, interval = 2e-3, 5e-5  # s: 0.2 periods of 10 ms, a snapshot at every sample
    expected = round(end / interval) + 1
    args = [DEM, "run", scene, "--quiet", "--out", h5,
            "--set", "particles.lattice.counts=[8,8,8]", "--set", "domain.x_length=8e-4",
            "--set", "domain.y_length=8e-4", "--set", "particles.agglomerate.centre_index=[4,4,4]",
            "--set", f"run.periods={end * 100}", "--set", f"output.series_interval={interval}",
            "--set", f"output.snapshot_interval={interval}", "--set", "output.checkpoint_interval=2e-4"]
    sim = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while sidecar_steps(xdmf) < 8 and sim.poll() is None:
        time.sleep(0.002)
    if sim.poll() is not None:
        fail(f"the run ended (status {sim.returncode}) before it could be killed with 8 snapshots")
    sim.send_signal(signal.SIGKILL)
    sim.wait()
    wait_until_readable(h5)
    kept = len(snapshots_of(h5))
    if not 8 <= kept < expected:
        fail(f"the killed run's file has {kept} snapshots, expected 8 to {expected - 1}")
    pv_check(xdmf, "--snapshots", str(kept))
    print(f"check_visualisation: killed with {kept} of {expected} snapshots flushed: the sidecar opens with {kept}")
    run([DEM, "run", "--resume", h5, "--quiet"])
    pv_check(xdmf, "--snapshots", str(expected))
    print(f"check_visualisation: resumed: the sidecar opens with all {expected} snapshots")


def check_bad_input(h5, out):
    empty = os.path.join(out, "no_snapshots.h5")
    for p in (empty, os.path.join(out, "no_snapshots.xdmf")):
        if os.path.exists(p):
            os.remove(p)
    run([DEM, "run", os.path.join(HERE, "..", "data", "scenes", "binary_collision.toml"), "--quiet", "--out", empty])
    if os.path.exists(os.path.join(out, "no_snapshots.xdmf")):
        fail("a run without snapshots wrote a sidecar")
    text = os.path.join(out, "not_hdf5.h5")
    with open(text, "w") as f:
        f.write("not an HDF5 file\n")
    other = os.path.join(out, "other.h5")
    with h5py.File(other, "w") as f:
        f["x"] = [1.0]
    missing = os.path.join(out, "missing.h5")
    target = os.path.join(out, "refused.out")
    # (arguments, what the message must say): the file named, or the option and its value.
    cases = [
        ([missing, "--format", "extxyz", "--out", target], [missing, "no such file"]),
        ([text, "--format", "lammps-dump", "--out", target], [text, "not an HDF5 file"]),
        ([other, "--format", "xdmf", "--out", target], [other, "not a dem run file (no root attribute 'n_particles')"]),
        ([empty, "--format", "extxyz", "--out", target], [empty, "no snapshots"]),
        ([h5, "--format", "pdb", "--out", target], ["--format pdb: expected extxyz, lammps-dump or xdmf"]),
        ([h5, "--format", "extxyz", "--every", "0", "--out", target], ["--every 0: expected an integer >= 1"]),
        ([h5, "--format", "extxyz", "--out", h5], [h5, "is the run file itself"]),
    ]
    size = os.path.getsize(h5)
    for args, says in cases:
        p = run([DEM, "export", *args], expect=2)
        for words in says:
            if words not in p.stderr:
                fail(f"dem export {' '.join(args)}: message {p.stderr.strip()!r} does not say {words!r}")
        if os.path.exists(target) or os.path.exists(target + ".tmp") or os.path.getsize(h5) != size:
            fail(f"dem export {' '.join(args)} wrote a file")
        print(f"check_visualisation: dem export {' '.join(os.path.basename(a) for a in args)}: exit 2, "
              f"{p.stderr.strip()!r}")
    with h5py.File(h5, "r") as f:
        f["snapshots"]  # the run file is untouched and still reads


def main():
    what, path, out = sys.argv[1:4]
    os.makedirs(out, exist_ok=True)
    {"extxyz": check_extxyz, "lammps": check_lammps, "xdmf": check_xdmf_elsewhere, "killed": check_killed,
     "bad-input": check_bad_input}[what](path, out)
    print("check_visualisation: OK", what)


if __name__ == "__main__":
    main()
