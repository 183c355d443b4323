#!/usr/bin/env python3
"""Check python/dem_h5 against h5py's raw reading of dem run files.

    check_python_reader.py [--rotating ROTATING.h5] RUN.h5 [RUN.h5 ...]

For each file (a run with snapshots, from tests/CMakeLists.txt):
- every dataset in the file, found by walking it with h5py, must be readable through the
  package, and equal the raw data exactly (values and dtype); so must every attribute of
  the root, of the snapshot and checkpoint groups and of every dataset (units,
  description). A dataset the package does not expose fails the check.
- the scene the package parses agrees with the root attributes the engine wrote;
- snapshot(t=...) picks the nearest snapshot (brute force over the times here);
- bonds_at(t) equals a replay of the events with a plain dict, at every sample and event
  time, and its size equals /series/bond_count at every sample; at the checkpoint it
  equals the bonds the engine saved there; bond_graph(t)'s largest component / N0 equals
  /series/cluster_fraction_bonds at every sample; if the snapshots hold the engine's
  `bonds` and per-particle `bond_count`, they equal the replay at the snapshot's time;
- the runs are frictionless: no angular_velocity anywhere, /series as before rotation;
  --rotating names a rotating run: its angular_velocity and rotational_kinetic_energy;
- a missing file, a non-HDF5 file and an HDF5 file that is not a dem run raise exceptions
  naming the file; the context manager closes the file.
All comparisons are exact: the package must return the stored numbers, not recomputed ones.
Exit status 0 if every check passes, 1 otherwise.
"""
import math
import os
import sys
import tempfile
import tomllib

import h5py
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import dem_h5  # noqa: E402

failures = []


def check(condition, message):
    if not condition:
        failures.append(message)


def raw_attr(value):
    """An attribute as h5py gives it, as a Python value (the comparison's reference)."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    return value


def same_value(a, b):
    """Exact equality of two attribute values, NaN equal to NaN, types included."""
    b = raw_attr(b)
    if isinstance(b, np.ndarray) or isinstance(a, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
    if isinstance(b, (float, np.floating)) and math.isnan(b):
        return isinstance(a, float) and math.isnan(a)
    return a == b and not isinstance(a, np.generic)  # a Python value, not a numpy scalar


def same_attrs(exposed, obj, where):
    check(list(exposed) == list(obj.attrs), f"{where}: attributes {list(exposed)} != {list(obj.attrs)}")
    for name, value in obj.attrs.items():
        check(name in exposed and same_value(exposed[name], value),
              f"{where}@{name}: {exposed.get(name)!r} != {value!r}")


def same_array(exposed, dataset, where):
    raw = dataset.asstr()[()] if h5py.check_string_dtype(dataset.dtype) else dataset[()]
    ok = (isinstance(exposed, np.ndarray) and exposed.dtype == raw.dtype and exposed.shape == raw.shape
          and np.array_equal(exposed, raw, equal_nan=raw.dtype.kind == "f"))
    check(ok, f"{where}: the package's array differs from h5py's "
              f"({getattr(exposed, 'dtype', type(exposed))} {getattr(exposed, 'shape', '')} "
              f"vs {raw.dtype} {raw.shape})")


def check_datasets(run, f, name):
    """Every dataset in the file, through the package's accessor for its place."""
    series, events = run.series(), run.events()
    snapshot_names = sorted(f["snapshots"].keys(), key=int) if "snapshots" in f else []
    snapshots = {n: run.snapshot(index=k) for k, n in enumerate(snapshot_names)}
    checkpoints = {str(s): run.checkpoint(slot=s) for s in run.checkpoint_slots}
    seen = []

    def visit(path, obj):
        if not isinstance(obj, h5py.Dataset):
            return
        seen.append(path)
        parts = path.split("/")
        where = f"{name}:/{path}"
        dataset_attrs = None
        if parts[0] == "series" and len(parts) == 2:
            column = parts[1]
            check(column in series, f"{where}: no column in series()")
            if column in series:
                same_array(series[column].to_numpy(), obj, where)
                dataset_attrs = {"units": series.attrs["units"][column],
                                 "description": series.attrs["descriptions"][column]}
        elif parts[0] == "events" and len(parts) == 2:
            column = parts[1]
            check(column in events, f"{where}: no column in events()")
            if column == "kind":
                kind = events["kind"]
                check(list(kind.cat.categories) == ["formed", "ruptured"],
                      f"{where}: categories {list(kind.cat.categories)}")
                check(np.array_equal(kind.cat.codes.to_numpy(), obj[()].astype(np.int8)), f"{where}: codes differ")
                check(((kind == "ruptured").to_numpy() == (obj[()] == 1)).all(), f"{where}: 'ruptured' is not kind 1")
            elif column in events:
                same_array(events[column].to_numpy(), obj, where)
            if column in events:
                dataset_attrs = {"units": events.attrs["units"][column],
                                 "description": events.attrs["descriptions"][column]}
        elif parts[0] == "snapshots" and len(parts) >= 3:
            snap = snapshots[parts[1]]
            key = "/".join(parts[2:])
            check(key in snap, f"{where}: not in snapshot(index={snap.index})")
            if key in snap:
                same_array(snap[key], obj, where)
                check(np.array_equal(getattr(snap, key, None), obj[()]) if "/" not in key else True,
                      f"{where}: snapshot.{key} differs")
                dataset_attrs = snap.dataset_attrs[key]
        elif parts[0] == "checkpoint" and len(parts) >= 4:
            cp = checkpoints[parts[1]]
            group, key = parts[2], "/".join(parts[3:])
            values = cp.groups.get(group, {})
            check(key in values, f"{where}: not in checkpoint(slot={parts[1]}).groups['{group}']")
            if key in values:
                same_array(values[key], obj, where)
                dataset_attrs = cp.dataset_attrs[group][key]
        else:
            check(False, f"{where}: a dataset dem_h5 does not expose")
        if dataset_attrs is not None:
            if parts[0] in ("series", "events"):  # only units and description are exposed there
                for a in ("units", "description"):
                    check(same_value(dataset_attrs[a], obj.attrs[a]), f"{where}@{a}: {dataset_attrs[a]!r}")
            else:
                same_attrs(dataset_attrs, obj, where)

    f.visititems(visit)
    # The documented datasets must be there at all (a file without them would pass above).
    for required in ("series/t", "series/bond_count", "events/kind", "checkpoint/0/system/position"):
        check(required in seen, f"{name}: /{required} missing from the file")
    check(len(snapshot_names) > 0, f"{name}: the run file has no snapshots (the test run must write some)")
    # The groups' own attributes.
    same_attrs(run.attrs, f, f"{name}:/")
    for n, snap in snapshots.items():
        same_attrs(snap.attrs, f["snapshots"][n], f"{name}:/snapshots/{n}")
        check(snap.t == f["snapshots"][n].attrs["t"] and snap.name == n, f"{name}:/snapshots/{n}: t or name")
    same_attrs(run.checkpoint_attrs(), f["checkpoint"], f"{name}:/checkpoint")
    for s, cp in checkpoints.items():
        check(sorted(cp.groups) == sorted(f["checkpoint"][s]), f"{name}:/checkpoint/{s}: groups {sorted(cp.groups)}")
        for group, values in cp.groups.items():
            raw = f["checkpoint"][s][group]
            attrs_only = {k: v for k, v in values.items() if k in raw.attrs}
            same_attrs(attrs_only, raw, f"{name}:/checkpoint/{s}/{group}")
            check(set(values) == set(raw.attrs) | {p for p, o in _datasets(raw)},
                  f"{name}:/checkpoint/{s}/{group}: keys {sorted(values)}")
    latest = f["checkpoint"].attrs["latest"]
    check(run.checkpoint().slot == latest and run.checkpoint().latest == latest,
          f"{name}: checkpoint() is not slot {latest}")
    return len(seen)


def _datasets(group):
    found = []
    group.visititems(lambda p, o: found.append((p, o)) if isinstance(o, h5py.Dataset) else None)
    return found


def check_root(run, f, name):
    a = f.attrs
    check(run.d == a["d"] and isinstance(run.d, float), f"{name}: run.d {run.d!r}")
    check(run.n0 == a["n0"] and isinstance(run.n0, int), f"{name}: run.n0 {run.n0!r}")
    check(run.n_particles == a["n_particles"], f"{name}: run.n_particles")
    check(run.period == 1.0 / a["frequency"], f"{name}: run.period {run.period} != 1 / {a['frequency']}")
    check(run.complete == (a["complete"] == 1) and isinstance(run.complete, bool), f"{name}: run.complete")
    check(run.scene_text == raw_attr(a["scene"]), f"{name}: run.scene_text")
    # The parsed scene against what the engine derived from it (independent of tomllib).
    scene = run.scene
    counts = scene["particles"]["lattice"]["counts"]
    check(math.prod(counts) == a["n_particles"], f"{name}: lattice {counts} vs n_particles {a['n_particles']}")
    check(scene["vibration"]["frequency"] == a["frequency"], f"{name}: scene frequency")
    check(scene["materials"]["agglomerate"]["diameter"] == a["d"], f"{name}: scene diameter vs d")
    check(scene["integrator"]["kind"] == raw_attr(a["integrator"]), f"{name}: scene integrator")
    check(scene == tomllib.loads(raw_attr(a["scene"])), f"{name}: run.scene")


def check_nearest_snapshot(run, f, name):
    times = [f["snapshots"][n].attrs["t"] for n in sorted(f["snapshots"].keys(), key=int)]
    check(np.array_equal(run.snapshot_times, np.array(times)), f"{name}: snapshot_times")
    queries = [times[0] - 1.0, times[-1] + 1.0] + list(times)
    for a, b in zip(times, times[1:]):
        gap = b - a
        queries += [a + 0.49 * gap, a + 0.51 * gap, (a + b) / 2]
    for t in queries:
        distances = [abs(tk - t) for tk in times]
        expected = distances.index(min(distances))  # the first of equal distances: the earlier
        snap = run.snapshot(t=t)
        check(snap.index == expected and snap.t == times[expected],
              f"{name}: snapshot(t={t!r}) gave index {snap.index}, expected {expected}")
    check(run.snapshot().index == len(times) - 1, f"{name}: snapshot() is not the last one")
    check(run.snapshot(index=-1).name == sorted(f["snapshots"].keys(), key=int)[-1], f"{name}: snapshot(index=-1)")


def replay_bonds(events, t):
    """The bonds at t by replaying the log in order with a dict (the independent reference)."""
    state = {}
    for te, i, j, kind in events:
        if te <= t:
            state[(i, j)] = kind
    return sorted(pair for pair, kind in state.items() if kind == 0)


def check_bonds(run, f, name):
    ev = f["events"]
    events = list(zip(ev["t"][()].tolist(), ev["i"][()].tolist(), ev["j"][()].tolist(), ev["kind"][()].tolist()))
    check(sum(1 for e in events if e[3] == 1) > 0,
          f"{name}: no ruptures in the test run (bonds_at would be checked on formation only)")
    series_t = f["series/t"][()]
    bond_count = f["series/bond_count"][()]
    cluster_fraction = f["series/cluster_fraction_bonds"][()]
    n0 = int(f.attrs["n0"])
    probes = sorted(set(series_t.tolist()) | {e[0] for e in events} | {-1.0, 1e9})
    for t in probes:
        got = run.bonds_at(t)
        check(got.dtype == np.uint32 and got.ndim == 2 and got.shape[1] == 2,
              f"{name}: bonds_at({t}) shape {got.shape}")
        check([tuple(p) for p in got.tolist()] == replay_bonds(events, t),
              f"{name}: bonds_at({t!r}) differs from the replay")
    for k, t in enumerate(series_t):
        got = run.bonds_at(t)
        # Exact: bond_count is the engine's own count at the sample, stored as a double.
        check(len(got) == bond_count[k],
              f"{name}: sample {k} (t = {t!r}): bonds_at {len(got)}, /series/bond_count {bond_count[k]}")
        graph = run.bond_graph(t)
        largest = max(len(c) for c in run.clusters(t))
        # The engine divides the same two integers: equal to the last bit.
        check(largest / n0 == cluster_fraction[k],
              f"{name}: sample {k}: largest cluster {largest}/{n0} vs cluster_fraction_bonds {cluster_fraction[k]}")
        check(graph.number_of_nodes() == n0 and graph.number_of_edges() == len(got), f"{name}: bond_graph({t}) size")
    # The agglomerate: the particles whose material is cohesive, from the raw snapshot.
    materials = list(tomllib.loads(raw_attr(f.attrs["scene"]))["materials"].values())
    types = f["snapshots"][sorted(f["snapshots"].keys(), key=int)[0]]["type"][()]
    cohesive = [k for k, m in enumerate(materials) if m.get("cohesive")]
    expected_nodes = sorted(int(p) for p in np.flatnonzero(np.isin(types, cohesive)))
    check(sorted(run.bond_graph(0.0).nodes) == expected_nodes,
          f"{name}: bond_graph nodes are not the cohesive particles")
    # Snapshots that carry the engine's own bond list (`bonds`, M x 2) and per-particle bond
    # counts (`bond_count`) must agree with the replay at the snapshot's time.
    for k in range(run.snapshot_count):
        snap = run.snapshot(index=k)
        if "bonds" in snap:
            saved = sorted(tuple(p) for p in np.sort(snap["bonds"], axis=1).tolist())
            check([tuple(p) for p in run.bonds_at(snap.t).tolist()] == saved,
                  f"{name}: bonds_at(snapshot {snap.name} time) != the snapshot's bonds")
        if "bond_count" in snap:
            degree = np.zeros(len(snap["bond_count"]), dtype=np.int64)
            np.add.at(degree, run.bonds_at(snap.t).ravel().astype(np.int64), 1)
            check(np.array_equal(degree, snap["bond_count"]), f"{name}: snapshot {snap.name} bond_count != degrees")
    # The checkpoint's saved bonds, written by the engine from its bond network.
    for slot in run.checkpoint_slots:
        system = f["checkpoint"][str(slot)]["system"]
        saved = sorted(zip(system["bond_i"][()].tolist(), system["bond_j"][()].tolist()))
        t = f["checkpoint"][str(slot)]["run"].attrs["time"]
        check([tuple(p) for p in run.bonds_at(t).tolist()] == saved,
              f"{name}: bonds_at(checkpoint {slot} time) != saved bonds")
    return len(events), sum(1 for e in events if e[3] == 1), len(series_t)


def check_errors():
    with tempfile.TemporaryDirectory() as tmp:
        missing = os.path.join(tmp, "missing.h5")
        try:
            dem_h5.open_run(missing)
            check(False, "open_run(missing file) did not raise")
        except FileNotFoundError as exc:
            check(missing in str(exc), f"missing file: message does not name it: {exc}")
        text = os.path.join(tmp, "text.h5")
        with open(text, "w") as out:
            out.write("not HDF5\n")
        other = os.path.join(tmp, "other.h5")
        with h5py.File(other, "w") as out:
            out.attrs["scene"] = "x = 1"
            out["data"] = np.arange(3)
        for path, words in ((text, "HDF5"), (other, "not a dem run file")):
            try:
                dem_h5.open_run(path)
                check(False, f"open_run({path}) did not raise")
            except dem_h5.DemFileError as exc:
                check(path in str(exc) and words in str(exc) and exc.path == path, f"{path}: message {exc}")


# The /series columns of a frictionless run, in the order written: those of the files
# written before rotation existed (docs/output.md).
FRICTIONLESS_SERIES = ["t", "t_star", "com_z_over_d", "wall_z", "cluster_fraction_bonds",
                       "cluster_fraction_contacts", "ke_agglomerate_over_surface", "bond_count",
                       "kinetic_energy", "granular_temperature", "contacts", "mechanical_energy",
                       "wall_work", "dissipated_energy"]


def check_frictionless(f, name):
    """The paper's scene has no friction: no angular_velocity anywhere, the /series of before."""
    named = []
    f.visit(lambda path: named.append(path) if path.rsplit("/", 1)[-1] in
            ("angular_velocity", "rotational_kinetic_energy") else None)
    check(not named, f"{name}: a frictionless run holds {named}")
    check(sorted(f["series"].keys()) == sorted(FRICTIONLESS_SERIES),
          f"{name}: /series has {sorted(f['series'].keys())}, expected {sorted(FRICTIONLESS_SERIES)}")


def check_rotating(path):
    """A rotating run (written by test_snapshot_extras): the angular velocities and the
    rotational energy through the package, equal to h5py's reading, with their units."""
    name = os.path.basename(path)
    with h5py.File(path, "r") as f, dem_h5.open_run(path) as run:
        snap = run.snapshot(index=0)
        raw = f["snapshots/000000/angular_velocity"]
        check("angular_velocity" in snap, f"{name}: snapshot 0 has no angular_velocity")
        check(np.array_equal(snap.angular_velocity, raw[:]) and snap.angular_velocity.shape == (run.n_particles, 3),
              f"{name}: angular_velocity differs from the file's")
        check(snap.units["angular_velocity"] == "rad/s", f"{name}: angular_velocity units {snap.units}")
        series = run.series()
        check("rotational_kinetic_energy" in series.columns, f"{name}: no series column rotational_kinetic_energy")
        check(np.array_equal(series["rotational_kinetic_energy"].to_numpy(), f["series/rotational_kinetic_energy"][:]),
              f"{name}: rotational_kinetic_energy differs from the file's")
        check(series.attrs["units"]["rotational_kinetic_energy"] == "J", f"{name}: rotational_kinetic_energy units")
        check(float(series["rotational_kinetic_energy"].iloc[0]) > 0, f"{name}: no rotational energy")
        print(f"{name}: angular_velocity {snap.angular_velocity.shape} (rad/s, max |w| = "
              f"{np.abs(snap.angular_velocity).max():.6g}) and rotational_kinetic_energy = "
              f"{float(series['rotational_kinetic_energy'].iloc[0]):.6g} J read through dem_h5")


def check_file(path):
    name = os.path.basename(path)
    with h5py.File(path, "r") as f, dem_h5.open_run(path) as run:
        check_frictionless(f, name)
        check_root(run, f, name)
        n_datasets = check_datasets(run, f, name)
        check_nearest_snapshot(run, f, name)
        n_events, n_ruptures, n_samples = check_bonds(run, f, name)
        n_snapshots = run.snapshot_count
    check(run.closed, f"{name}: the file is open after the with block")
    try:
        run.series()
        check(False, f"{name}: series() on a closed run did not raise")
    except ValueError:
        pass
    print(f"{name}: {n_datasets} datasets, {n_samples} samples, {n_events} events ({n_ruptures} ruptures), "
          f"{n_snapshots} snapshots compared")


def main():
    if len(sys.argv) < 2:
        sys.stderr.write(__doc__)
        return 2
    paths = sys.argv[1:]
    if paths[0] == "--rotating":
        check_rotating(paths[1])
        paths = paths[2:]
    for path in paths:
        check_file(path)
    check_errors()
    for message in failures:
        print("FAIL:", message)
    print(f"{len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
