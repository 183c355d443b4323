#!/usr/bin/env python3
"""What `dem verify` finds in a run file damaged at random (docs/reliability.md, "Damaged
files").

usage: damage_experiment.py DEM RUN.h5 TRIALS [--seed S] [--first BYTES] [--bytes N]

Each trial overwrites N (default 16) consecutive bytes of a copy of RUN.h5 at a random
offset (in the first BYTES of the file if given, where HDF5 keeps most of its metadata)
with random bytes, runs `DEM verify` on it, and sorts the outcome: the reason `dem verify`
gave (exit 1), or, when it said intact (exit 0), whether h5py reads every attribute and
dataset exactly as in RUN.h5 (harmless: the bytes were not used) or not (undetected, with
the names of what changed).
"""
import argparse
import collections
import os
import random
import subprocess
import tempfile

import h5py
import numpy as np


def content(path):
    """Every attribute and dataset of the file, as bytes."""
    found = {}
    with h5py.File(path, "r") as f:
        def grab(name, obj):
            for key, value in obj.attrs.items():
                found[name + "@" + key] = np.asarray(value).tobytes() if not isinstance(value, str) else value
            if isinstance(obj, h5py.Dataset):
                found[name] = obj[()].tobytes()
        grab("/", f)
        f.visititems(grab)
    return found


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("dem")
    parser.add_argument("run")
    parser.add_argument("trials", type=int)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--first", type=int, default=0, help="damage only the first BYTES of the file")
    parser.add_argument("--bytes", type=int, default=16)
    args = parser.parse_args()
    original = open(args.run, "rb").read()
    reference = content(args.run)
    span = min(args.first or len(original), len(original)) - args.bytes
    rng = random.Random(args.seed)
    outcomes = collections.Counter()
    with tempfile.TemporaryDirectory() as work:
        copy = os.path.join(work, "damaged.h5")
        for _ in range(args.trials):
            damaged = bytearray(original)
            at = rng.randrange(span)
            damaged[at:at + args.bytes] = bytes(rng.randrange(256) for _ in range(args.bytes))
            open(copy, "wb").write(damaged)
            r = subprocess.run([args.dem, "verify", copy], capture_output=True, text=True, timeout=600)
            if r.returncode != 0:
                reason = r.stderr.strip().split(": ", 3)[-1]
                outcomes[f"exit {r.returncode}: {reason.split(' (')[0]}"] += 1
                continue
            try:
                changed = sorted(k for k, v in content(copy).items() if reference.get(k) != v)
            except Exception as e:  # h5py fails where dem verify did not
                outcomes[f"exit 0, h5py fails: {e}"] += 1
                continue
            if changed:
                outcomes["exit 0, undetected change of " + ", ".join(changed)] += 1
            else:
                outcomes["exit 0, harmless (every attribute and dataset as before)"] += 1
    where = f"the first {args.first} bytes" if args.first else "anywhere"
    print(f"{args.trials} overwrites of {args.bytes} random bytes, {where} in {args.run} ({len(original)} bytes), "
          f"seed {args.seed}:")
    for outcome, count in outcomes.most_common():
        print(f"{count:6d}  {outcome}")


if __name__ == "__main__":
    main()
