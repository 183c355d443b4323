#!/usr/bin/env python3
"""The run file's root attribute `phi` is vibration.phi as given (docs/output.md), not the
energy ratio recomputed from the amplitude, which reads 16.999999999999996 for phi = 17.

    check_phi_attribute.py DEM SCENE WORK_DIR
"""
import pathlib
import subprocess
import sys

import h5py

dem, scene, work = sys.argv[1], sys.argv[2], pathlib.Path(sys.argv[3])
work.mkdir(parents=True, exist_ok=True)
failed = False
for override, want in [(None, 17.0), ("vibration.phi=4.2", 4.2), ("vibration.phi=30", 30.0)]:
    out = work / "phi.h5"
    out.unlink(missing_ok=True)
    args = [dem, "run", scene, "--quiet", "--out", str(out), "--set", "run.periods=0.001"]
    if override:
        args += ["--set", override]
    subprocess.run(args, check=True, timeout=120, stdout=subprocess.DEVNULL)
    with h5py.File(out, "r") as f:
        phi = float(f.attrs["phi"])
    # Exactly: the attribute is the number of the scene, converted once from its text.
    ok = phi == want
    print(("ok  " if ok else "FAIL"), f"{override or 'paper.toml'}: phi = {phi!r}, want {want!r}")
    failed |= not ok
sys.exit(1 if failed else 0)
