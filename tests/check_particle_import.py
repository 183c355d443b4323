#!/usr/bin/env python3
"""particles.from_file end to end (docs/scene.md): a LAMMPS data file written by LAMMPS itself
(tests/data/lammps/settle_bed.in) and a CSV file written here are imported by `dem run`; the
positions and velocities at t = 0 (the first snapshot, read with h5py) must be the file's.
Then a malformed file of each kind must be refused with exit status 2, a message naming the
file, the line and the reason, and no output file.

    check_particle_import.py DEM SCENE DATA_FILE WORK_DIR
"""
import pathlib
import subprocess
import sys

import h5py
import numpy as np

# Absolute paths: a relative particles.from_file is read from the scene file's folder.
dem, scene = sys.argv[1], sys.argv[2]
data_file, work = pathlib.Path(sys.argv[3]).resolve(), pathlib.Path(sys.argv[4]).resolve()
work.mkdir(parents=True, exist_ok=True)
failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)
    return ok


def read_lammps(path):
    """Atoms (id type diameter density x y z [ix iy iz]) and Velocities (id vx vy vz ...) by id."""
    atoms, velocities, section = {}, {}, None
    for line in path.read_text().splitlines()[1:]:
        text = line.split("#")[0].strip()
        if not text:
            continue
        if text[0].isalpha():
            section = text
            continue
        w = text.split()
        if section == "Atoms":
            atoms[int(w[0])] = (int(w[1]), [float(x) for x in w[4:7]])
        elif section == "Velocities":
            velocities[int(w[0])] = [float(x) for x in w[1:4]]
    return atoms, velocities


def run_dem(particle_file, out, extra=(), scene_file=scene):
    if out.exists():
        out.unlink()
    return subprocess.run([dem, "run", str(scene_file), "--quiet", "--out", str(out),
                           "--set", f"particles.from_file={particle_file}", *extra],
                          capture_output=True, text=True, timeout=120)


def first_snapshot(out):
    with h5py.File(out, "r") as f:
        snap = f["snapshots"]["000000"]
        return float(snap.attrs["t"]), snap["position"][:], snap["velocity"][:], snap["type"][:]


# --- the LAMMPS data file ---------------------------------------------------------------
atoms, velocities = read_lammps(data_file)
n = len(atoms)
check(200 <= n <= 500 and sorted(atoms) == list(range(1, n + 1)), f"LAMMPS wrote {n} atoms with ids 1..{n}")
out = work / "from_lammps.h5"
r = run_dem(data_file, out)
if not check(r.returncode == 0, f"dem run imports {data_file.name} (exit {r.returncode}: {r.stderr.strip()})"):
    sys.exit(1)
t, x, v, types = first_snapshot(out)
want_x = np.array([atoms[i][1] for i in range(1, n + 1)])
want_v = np.array([velocities.get(i, [0.0, 0.0, 0.0]) for i in range(1, n + 1)])
check(t == 0.0, "the first snapshot is at t = 0")
# Exact: dem and Python both convert the same decimal text to the nearest double, and
# nothing moves the particles before the first snapshot.
check(x.shape == (n, 3) and np.array_equal(x, want_x), "positions at t = 0 are the data file's (atom id k -> particle k-1)")
check(np.array_equal(v, want_v), "velocities at t = 0 are the data file's Velocities")

# The agglomerate (particles.agglomerate.centre, radius in the scene) recomputed here: the
# particle nearest the centre point (minimum image in x and y), then every particle within
# the radius of it; the factor 1 + 1e-9 is the loader's, absorbing round-off.
L = 1.0e-3
centre_point, radius = np.array([5.0e-4, 5.0e-4, 5.0e-5]), 1.5e-4


def distances(points, to):
    d = points - to
    d[:, :2] -= L * np.round(d[:, :2] / L)
    return np.linalg.norm(d, axis=1)


centre = want_x[np.argmin(distances(want_x, centre_point))]
members = distances(want_x, centre) <= radius * (1 + 1e-9)
check(members.sum() >= 5 and np.array_equal(types == 1, members),
      f"the agglomerate is the {members.sum()} particles within {radius} m of the particle nearest the centre")

# --- a CSV file written here: the same bed in reverse order, with velocities -------------
csv = work / "bed.csv"
rows = list(reversed(range(n)))
rng = np.random.default_rng(7)
csv_v = rng.uniform(-0.01, 0.01, (n, 3))
with csv.open("w") as f:
    f.write("# the LAMMPS bed, reversed\nmaterial, z, y, x, vx, vy, vz\n")
    for k, i in enumerate(rows):
        f.write(f"bed, {want_x[i][2]!r}, {want_x[i][1]!r}, {want_x[i][0]!r}, "
                f"{csv_v[k][0]!r}, {csv_v[k][1]!r}, {csv_v[k][2]!r}\n")
out = work / "from_csv.h5"
r = run_dem(csv, out, ["--set", 'particles.type_materials=["bed"]'])
check(r.returncode == 2 and "type_materials" in r.stderr, "type_materials with a CSV file is refused")
# The scene's type_materials goes with the LAMMPS format: for the CSV file the scene is
# rewritten without it.
csv_scene = work / "csv_scene.toml"
csv_scene.write_text(pathlib.Path(scene).read_text().replace('type_materials = ["bed"]', ""))
r = run_dem(csv, out, scene_file=csv_scene)
if not check(r.returncode == 0, f"dem run imports {csv.name} (exit {r.returncode}: {r.stderr.strip()})"):
    sys.exit(1)
t, x, v, types = first_snapshot(out)
check(np.array_equal(x, want_x[rows]), "positions at t = 0 are the CSV rows' (row k -> particle k), columns by name")
check(np.array_equal(v, csv_v), "velocities at t = 0 are the CSV's")

# --- malformed files: exit 2, the file, the line, the reason; nothing written -------------
good_csv = "x,y,z,material\n1e-4,1e-4,1e-4,bed\n2e-4,1e-4,1e-4,bed\n"
lines = data_file.read_text().splitlines()
atoms_at = lines.index("Atoms # sphere")
first_atom = atoms_at + 2  # 0-based index of the first Atoms line
atom_words = lines[first_atom].split()


def data_with(index, new_line):
    edited = list(lines)
    if new_line is None:
        del edited[index]
    else:
        edited[index] = new_line
    return "\n".join(edited) + "\n"


def atom_line(**changes):
    w = list(atom_words)
    for k, value in changes.items():
        w[{"id": 0, "type": 1, "diameter": 2, "x": 4}[k]] = value
    return " ".join(w)


second_id = lines[first_atom + 1].split()[0]
cases = [
    # name, file name, text, line, reason
    ("CSV: bad number", "bad_number.csv", "x,y,z,material\n1e-4,abc,1e-4,bed\n", 2, "bad number `abc` for y (m)"),
    ("CSV: missing column", "missing_column.csv", "x,y,material\n1e-4,1e-4,bed\n", 1, "no column `z`"),
    ("CSV: wrong field count", "wrong_count.csv", good_csv + "3e-4,1e-4,bed\n", 4, "3 fields, but the header names 4"),
    ("CSV: unknown material", "unknown_material.csv", "x,y,z,material\n1e-4,1e-4,1e-4,sand\n", 2,
     "unknown material `sand`"),
    ("CSV: outside the box", "outside.csv", "x,y,z,material\n2e-3,1e-4,1e-4,bed\n", 2, "outside the box"),
    ("LAMMPS: bad number", "bad_number.data", data_with(first_atom, atom_line(x="1.0e-4x")), first_atom + 1,
     "bad number `1.0e-4x` for x (m)"),
    ("LAMMPS: wrong count", "wrong_count.data", data_with(first_atom, None), atoms_at + 1,
     f"the Atoms section has {n - 1} lines, but the header says {n} atoms"),
    ("LAMMPS: atom id out of range", "id_range.data", data_with(first_atom, atom_line(id=str(n + 1))),
     first_atom + 1, f"atom id {n + 1} is out of range"),
    ("LAMMPS: duplicate id", "duplicate_id.data", data_with(first_atom + 1, atom_line()), first_atom + 2,
     f"atom id {atom_words[0]} is given twice (first on line {first_atom + 1})"),
    ("LAMMPS: unknown type", "unknown_type.data", data_with(first_atom, atom_line(type="2")), first_atom + 1,
     "atom type 2 is not one of the header's 1 atom types"),
    ("LAMMPS: diameter of another material", "diameter.data", data_with(first_atom, atom_line(diameter="1.2e-4")),
     first_atom + 1, "has diameter 0.00012 m, material bed has 0.0001 m"),
    ("LAMMPS: units other than si", "units.data", data_with(0, lines[0] + ", units = cgs"), 1,
     "LAMMPS units `cgs`"),
]
check(second_id != atom_words[0], "the data file's first two atoms differ (for the duplicate case)")
for name, file_name, text, line, reason in cases:
    path = work / file_name
    path.write_text(text)
    out = work / "refused.h5"
    r = run_dem(path, out, scene_file=scene if file_name.endswith(".data") else csv_scene)
    message = r.stderr.strip()
    ok = r.returncode == 2 and f"{path}:{line}: " in message and reason in message and not out.exists()
    check(ok, f"{name}: exit {r.returncode}, {message!r}")

sys.exit(1 if failures else 0)
