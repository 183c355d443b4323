#!/usr/bin/env python3
"""Summarize a dem output file (layout: docs/output.md) and check that it is well formed.

    summarize_run.py RUN.h5 [--require-complete]

Prints particle counts, the number of samples, bond events by kind (all, and at t = 0),
the first and last com_z_over_d, the snapshots, the complete flag and the series present.

Exit status: 0 the file is well formed; 1 it is malformed (missing root attributes or
datasets, series of different lengths, ...) or, with --require-complete, the run did not
finish (complete != 1); 2 the file cannot be opened or the arguments are wrong.

To read the file of a run that is still going, set HDF5_USE_FILE_LOCKING=FALSE.
"""
import argparse
import sys

try:
    import h5py
    import numpy as np
except ImportError as exc:  # pragma: no cover - depends on the interpreter
    sys.stderr.write(
        f"summarize_run.py: {exc} (interpreter {sys.executable}); install python3-h5py "
        "or run with the system python, e.g. /usr/bin/python3\n")
    sys.exit(2)

ROOT_ATTRIBUTES = ["scene", "version", "n_particles", "n0", "d", "phi", "amplitude",
                   "frequency", "integrator", "dt", "complete"]
REQUIRED_SERIES = ["t"]
EVENT_DATASETS = ["t", "i", "j", "kind", "overlap", "normal_velocity"]
EVENT_KINDS = {0: "formed", 1: "ruptured"}


def text(value):
    """A string attribute as str (h5py gives str for variable-length, bytes for fixed)."""
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    return str(value)


def kind_counts(kind):
    counts = {name: int(np.count_nonzero(kind == code)) for code, name in EVENT_KINDS.items()}
    return ", ".join(f"{name} {n}" for name, n in counts.items())


def one_d_length(group, name, where, errors):
    """Length of the 1-D dataset group[name], or None (with an error) if it is not one."""
    if name not in group:
        errors.append(f"missing dataset {where}/{name}")
        return None
    obj = group[name]
    if not isinstance(obj, h5py.Dataset) or obj.ndim != 1:
        errors.append(f"{where}/{name} is not a 1-D dataset")
        return None
    return obj.shape[0]


def summarize(f, errors):
    attrs = f.attrs
    for name in ROOT_ATTRIBUTES:
        if name not in attrs:
            errors.append(f"missing root attribute '{name}'")

    def attr(name, default=None):
        return attrs[name] if name in attrs else default

    n_particles = attr("n_particles")
    complete = attr("complete")
    print(f"version:          {text(attr('version', '?'))}")
    print(f"n_particles:      {n_particles}")
    print(f"n0:               {attr('n0')}")
    print(f"d:                {attr('d')} m")
    print(f"phi:              {attr('phi')}")
    print(f"amplitude:        {attr('amplitude')} m, frequency {attr('frequency')} Hz")
    print(f"integrator:       {text(attr('integrator', '?'))}, dt = {attr('dt')} s")
    if complete is not None and int(complete) not in (0, 1):
        errors.append(f"root attribute 'complete' is {complete}, expected 0 or 1")

    # /series
    n_samples = None
    if not isinstance(f.get("series"), h5py.Group):
        errors.append("missing group /series")
        series = {}
    else:
        series = f["series"]
        for name in REQUIRED_SERIES:
            if name not in series:
                errors.append(f"missing dataset /series/{name}")
        lengths = {}
        for name in series:
            n = one_d_length(series, name, "/series", errors)
            if n is not None:
                lengths[name] = n
                for a in ("units", "description"):
                    if a not in series[name].attrs:
                        errors.append(f"/series/{name} has no '{a}' attribute")
        if len(set(lengths.values())) > 1:
            detail = ", ".join(f"{k} {v}" for k, v in sorted(lengths.items()))
            errors.append(f"/series datasets differ in length: {detail}")
        if lengths:
            n_samples = min(lengths.values())
    print(f"samples:          {n_samples if n_samples is not None else 'n/a'}")
    if "com_z_over_d" in series and n_samples:
        com = series["com_z_over_d"]
        print(f"com_z_over_d:     first {com[0]:.6g}, last {com[n_samples - 1]:.6g}")
    else:
        print("com_z_over_d:     n/a")

    # /events
    if not isinstance(f.get("events"), h5py.Group):
        errors.append("missing group /events")
    else:
        events = f["events"]
        lengths = {name: one_d_length(events, name, "/events", errors) for name in EVENT_DATASETS}
        known = {k: v for k, v in lengths.items() if v is not None}
        if len(set(known.values())) > 1:
            detail = ", ".join(f"{k} {v}" for k, v in known.items())
            errors.append(f"/events datasets differ in length: {detail}")
        if len(known) == len(EVENT_DATASETS) and len(set(known.values())) == 1:
            t = events["t"][()]
            kind = events["kind"][()]
            bad = np.setdiff1d(np.unique(kind), list(EVENT_KINDS))
            if bad.size:
                errors.append(f"/events/kind has values other than 0 and 1: {bad.tolist()}")
            at_zero = t == 0.0
            print(f"events:           {t.size} ({kind_counts(kind)})")
            print(f"events at t = 0:  {int(np.count_nonzero(at_zero))} "
                  f"({kind_counts(kind[at_zero])})")
            if n_particles is not None and t.size:
                top = max(int(events["i"][()].max()), int(events["j"][()].max()))
                if top >= int(n_particles):
                    errors.append(f"/events has particle id {top} >= n_particles {n_particles}")

    # /snapshots (optional)
    snapshots = f.get("snapshots")
    if snapshots is None:
        print("snapshots:        none")
    elif not isinstance(snapshots, h5py.Group):
        errors.append("/snapshots is not a group")
    else:
        names = sorted(snapshots)
        times = []
        for name in names:
            snap = snapshots[name]
            where = f"/snapshots/{name}"
            if "t" not in snap.attrs:
                errors.append(f"{where} has no attribute 't'")
            else:
                times.append(float(snap.attrs["t"]))
            n = int(n_particles) if n_particles is not None else None
            for ds, shape in (("position", (n, 3)), ("velocity", (n, 3)), ("type", (n,))):
                if ds not in snap:
                    errors.append(f"missing dataset {where}/{ds}")
                elif n is not None and snap[ds].shape != shape:
                    errors.append(f"{where}/{ds} has shape {snap[ds].shape}, expected {shape}")
        span = f" (t = {times[0]:.6g} .. {times[-1]:.6g} s)" if times else ""
        print(f"snapshots:        {len(names)}{span}")

    print(f"complete:         {complete}")
    print(f"series:           {', '.join(sorted(series)) if series else 'none'}")
    return complete


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file", help="dem output file (.h5)")
    parser.add_argument("--require-complete", action="store_true",
                        help="exit 1 unless the run finished (root attribute complete = 1)")
    args = parser.parse_args()
    try:
        f = h5py.File(args.file, "r")
    except OSError as exc:
        hint = ""
        if "lock" in str(exc):
            hint = " (is the run still going? set HDF5_USE_FILE_LOCKING=FALSE to read it)"
        sys.stderr.write(f"summarize_run.py: cannot open {args.file}: {exc}{hint}\n")
        return 2
    errors = []
    with f:
        print(f"file:             {args.file}")
        complete = summarize(f, errors)
    for e in errors:
        sys.stderr.write(f"summarize_run.py: {args.file}: malformed: {e}\n")
    if errors:
        return 1
    if args.require_complete and (complete is None or int(complete) != 1):
        sys.stderr.write(f"summarize_run.py: {args.file}: incomplete run (complete = {complete})\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
