#!/usr/bin/env python3
"""One check per item of the "Why" list of the issue that made `dem` easy to see, script, feed
and trust (a new user's first hour): each check runs the `dem` program the way that user did and
asserts the behaviour they should have found. Run against a `dem` built before that work, every
check fails; after it, every check passes.

    check_user_surprises.py DEM_EXE SOURCE_DIR WORK_DIR [--only NAME,...]

Exit status 0 if every check passed, 1 otherwise; one line per check.
"""
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np

EXE, SRC, WORK = Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve(), Path(sys.argv[3]).resolve()
ONLY = set(sys.argv[sys.argv.index("--only") + 1].split(",")) if "--only" in sys.argv else None
PAPER = SRC / "data/scenes/paper.toml"
PY = "/usr/bin/python3" if Path("/usr/bin/python3").exists() else sys.executable


class Failed(Exception):
    pass


def expect(condition, what):
    if not condition:
        raise Failed(what)


def dem(*args, cwd=None, timeout=300, stdin=subprocess.DEVNULL):
    """Runs dem with stdout and stderr captured (so stdout is not a terminal)."""
    return subprocess.run([str(EXE), *map(str, args)], cwd=cwd or WORK, capture_output=True, text=True,
                          timeout=timeout, stdin=stdin)


def fresh(name):
    """An empty folder of its own for one check."""
    d = WORK / name
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    return d


_short_run = {}


def short_paper_run(*sets, snapshots=True):
    """The paper's scene for 0.02 periods (with snapshots), run once per argument list."""
    key = (sets, snapshots)
    if key not in _short_run:
        d = fresh(f"short_{len(_short_run)}")
        args = ["run", PAPER, "--set", "run.periods=0.02", *[a for s in sets for a in ("--set", s)]]
        if snapshots:
            args += ["--set", "output.snapshot_interval=1e-4"]
        r = dem(*args, "--out", d / "run.h5")
        expect(r.returncode == 0, f"the short paper run failed: {r.stderr.strip()[-300:]}")
        _short_run[key] = d / "run.h5"
    return _short_run[key]


CHECKS = []


def check(name, why):
    def register(fn):
        CHECKS.append((name, why, fn))
        return fn
    return register


# --- seeing it --------------------------------------------------------------------------------

@check("paraview_opens", "ParaView opens nothing (OpenDataFile: no reader found)")
def _():
    h5 = short_paper_run()
    xdmf = h5.with_suffix(".xdmf")
    expect(xdmf.exists(), f"no {xdmf.name} beside {h5.name}")
    script = ("from paraview.simple import *\n"
              f"r = OpenDataFile(r'{xdmf}')\n"
              "r.UpdatePipelineInformation()\n"
              "times = list(r.TimestepValues) if hasattr(r.TimestepValues, '__len__') else [r.TimestepValues]\n"
              "r.UpdatePipeline(times[-1])\n"
              "info = r.GetDataInformation()\n"
              "print('STEPS', len(times), 'POINTS', info.GetNumberOfPoints())\n")
    with h5py.File(h5) as f:
        n_snap = len(f["snapshots"])
    r = subprocess.run(["pvpython", "--force-offscreen-rendering", "-c", script], capture_output=True, text=True,
                       timeout=300)
    m = re.search(r"STEPS (\d+) POINTS (\d+)", r.stdout)
    expect(m is not None, f"pvpython could not read {xdmf.name}: {(r.stdout + r.stderr).strip()[-300:]}")
    steps, points = int(m.group(1)), int(m.group(2))
    expect(steps == n_snap, f"ParaView sees {steps} time steps, the file has {n_snap} snapshots")
    # The particles' grid (4096 points) plus the bonds' grid over the same points, if ParaView
    # merges the two grids of a step into one dataset.
    expect(points in (4096, 2 * 4096), f"ParaView sees {points} points at the last step, expected 4096 per grid")


@check("ovito_format", "OVITO has no format to read")
def _():
    h5 = short_paper_run()
    out = WORK / "export.extxyz"
    out.unlink(missing_ok=True)
    r = dem("export", h5, "--format", "extxyz", "--out", out)
    expect(r.returncode == 0 and out.exists(), f"dem export --format extxyz failed: {r.stderr.strip()[-300:]}")
    r = subprocess.run([PY, "-c", f"import ase.io; fr = ase.io.read(r'{out}', index=':'); "
                        f"print(len(fr), len(fr[-1]))"], capture_output=True, text=True, timeout=120)
    with h5py.File(h5) as f:
        n_snap = len(f["snapshots"])
    expect(r.stdout.split() == [str(n_snap), "4096"], f"ase reads {r.stdout.strip()!r} {r.stderr.strip()[-200:]}")


@check("batch_log", "on a batch system (stdout not a terminal) a run prints nothing until it ends")
def _():
    d = fresh("batch_log")
    p = subprocess.Popen([str(EXE), "run", PAPER, "--set", "run.periods=0.05", "--out", d / "run.h5"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=d)
    first = p.stdout.readline()  # arrives while the run goes: a header or a first line
    seen_while_running = p.poll() is None and first != ""
    out, _ = p.communicate(timeout=300)
    lines = (first + out).splitlines()
    expect(p.returncode == 0, "the run failed")
    expect(seen_while_running, "nothing was printed while the run was going")
    with h5py.File(d / "run.h5") as f:
        samples = len(f["series/t"])
    numeric = [l for l in lines if re.fullmatch(r"\s*[-+0-9.eE]+(\s+[-+0-9.eEnaif]+){7,}\s*", l)]
    expect(len(numeric) >= samples - 1, f"{len(numeric)} log lines for {samples} samples")
    log = d / "run.log"
    r = dem("run", PAPER, "--set", "run.periods=0.01", "--out", d / "run2.h5", "--log", log)
    expect(r.returncode == 0 and log.exists(), f"--log FILE: {r.stderr.strip()[-200:]}")


# --- a command line that does not surprise ----------------------------------------------------

@check("bench_elsewhere", "dem bench works only from the repository root")
def _():
    d = fresh("bench_elsewhere")
    r = dem("bench", "--no-large", "--windows", "1", "--steps", "10", cwd=d, timeout=600)
    expect(r.returncode == 0, f"exit {r.returncode}: {r.stderr.strip()[-300:]}")


@check("study_elsewhere_writes_nothing_first", "study breakage first creates an empty docs/ in the current folder")
def _():
    d = fresh("study_elsewhere")
    r = dem("study", "breakage", "--scene", "no_such_scene.toml", cwd=d)
    expect(r.returncode == 2, f"a missing scene: exit {r.returncode}, expected 2")
    expect(list(d.iterdir()) == [], f"left behind: {[p.name for p in d.iterdir()]}")


@check("study_defaults_not_docs", "--out-dir and --docs default to docs: a study overwrites the committed reports")
def _():
    def default(help_text, option):
        """The default CLI11 shows for an option: `--opt TEXT=value` or `(default: value)`."""
        line = next((l for l in help_text.splitlines() if l.strip().startswith(option + " ")), "")
        m = re.search(option + r"\s+\S+?=(\S+)", line) or re.search(r"\(default: ([^)]*)\)", line)
        return m.group(1).strip('"') if m else None

    text = dem("study", "breakage", "--help").stdout
    out_dir, docs = default(text, "--out-dir"), default(text, "--docs")
    expect(out_dir is not None and docs is not None, "no defaults shown for --out-dir and --docs")
    expect("docs" not in (out_dir, docs), f"study breakage defaults: --out-dir {out_dir}, --docs {docs}")
    wp_docs = default(dem("study", "work-precision", "--help").stdout, "--docs")
    expect(wp_docs is not None and wp_docs != "docs", f"study work-precision --docs defaults to {wp_docs}")


@check("study_report_script_found", "with --scene a study computes everything, then cannot find its report script")
def _():
    d = fresh("study_report")
    small = ["--set", "particles.lattice.counts=[6,6,6]", "--set", "domain.x_length=6e-4", "--set",
             "domain.y_length=6e-4", "--set", "particles.agglomerate.centre_index=[3,3,3]"]
    r = dem("study", "breakage", "--scene", PAPER, "--protocol", "lattice", "--phi", "10", "--replicas", "1",
            "--periods", "0.01", "--sample", "0.002", "--fit-from", "0", "--compare-integrator", "",
            "--bootstrap", "50", *small, "--jobs", "1", cwd=d, timeout=600)
    expect(r.returncode == 0, f"exit {r.returncode}: {r.stderr.strip()[-300:]}")
    reports = list(d.rglob("reproduction.md"))
    expect(len(reports) == 1, f"the report was not written under {d} ({[str(p) for p in reports]})")
    expect(not (d / "docs").exists() or reports[0].parent != d / "docs", "the report went into ./docs")


@check("out_refuses_existing", "--out onto an existing file replaces a complete run silently")
def _():
    d = fresh("out_existing")
    h5 = d / "run.h5"
    r = dem("run", PAPER, "--set", "run.periods=0.002", "--out", h5)
    expect(r.returncode == 0, f"the first run failed: {r.stderr.strip()[-300:]}")
    before = h5.read_bytes()
    r = dem("run", PAPER, "--set", "run.periods=0.001", "--out", h5)
    expect(r.returncode == 2, f"exit {r.returncode}, expected 2")
    expect(h5.read_bytes() == before, "the existing file was changed")
    expect("--force" in r.stderr, f"the message gives no way out: {r.stderr.strip()}")


@check("out_missing_folder", "--out nodir/run.h5 prints a raw HDF5 error stack")
def _():
    d = fresh("missing_folder")
    r = dem("run", PAPER, "--set", "run.periods=0.001", "--out", "nodir/run.h5", cwd=d)
    expect(r.returncode == 2, f"exit {r.returncode}, expected 2")
    expect("HDF5-DIAG" not in r.stderr and "nodir" in r.stderr and "does not exist" in r.stderr,
           f"message: {r.stderr.strip()[:300]}")


@check("run_time_overrides_periods", "--set run.time on a scene with run.periods is refused")
def _():
    d = fresh("run_time")
    r = dem("run", PAPER, "--set", "run.time=0.0002", "--out", d / "run.h5")
    expect(r.returncode == 0, f"exit {r.returncode}: {r.stderr.strip()}")
    with h5py.File(d / "run.h5") as f:
        t_end = f["series/t"][-1]
    expect(abs(t_end - 2e-4) < 1e-12, f"the run ended at {t_end!r} s, not run.time = 2e-4 s")


def message_of(*sets):
    r = dem("run", PAPER, *[a for s in sets for a in ("--set", s)], "--out", WORK / "never.h5")
    expect(r.returncode == 2, f"--set {' '.join(sets)}: exit {r.returncode}, expected 2")
    expect(not (WORK / "never.h5").exists(), "an output file was written for bad input")
    return r.stderr.strip()


@check("dt_blames_dt", "--set integrator.dt=3.17 blames run.periods")
def _():
    m = message_of("integrator.dt=3.17")
    expect("integrator.dt" in m and "(--set)" in m and not re.search(r":\s*run\.periods:", m), f"message: {m}")


@check("frequency_blames_frequency", "--set vibration.frequency=0.1 blames walls.top.z")
def _():
    m = message_of("vibration.frequency=0.1")
    expect(re.search(r"vibration\.frequency", m) and "(--set)" in m and not re.search(r":\s*walls\.top\.z:", m),
           f"message: {m}")


@check("unknown_key_lists_keys", "an unknown key with no near match gets no list of the valid keys")
def _():
    m = message_of("output.dump_interval=1")
    expect("series_interval" in m and "snapshot_interval" in m, f"message: {m}")
    m = message_of("run.steps=10")
    expect("periods" in m and "time" in m, f"message: {m}")


@check("unit_hint_works", '--set vibration.frequency="100 Hz" gets a hint that leads to a second error')
def _():
    m = message_of("vibration.frequency=100 Hz")
    hint = re.search(r"(vibration\.frequency=\S+)", m.replace("`", " ").replace("'", " "))
    expect(hint is not None, f"no corrected override in the message: {m}")
    suggested = hint.group(1).rstrip(".,;)")
    d = fresh("unit_hint")
    r = dem("run", PAPER, "--set", suggested, "--set", "run.periods=0.001", "--out", d / "run.h5")
    expect(r.returncode == 0, f"the suggested `--set {suggested}` fails: {r.stderr.strip()}")


@check("bare_path_from_run", "a bare path for particles.from_run needs inner quotes")
def _():
    h5 = short_paper_run(snapshots=False)
    d = fresh("bare_path")
    r = dem("run", PAPER, "--set", f"particles.from_run={h5}", "--set", "run.periods=0.001", "--out", d / "b.h5")
    expect(r.returncode == 0, f"exit {r.returncode}: {r.stderr.strip()}")


@check("set_origin_everywhere", "two messages omit the (--set) origin that docs/scene.md promises")
def _():
    bad = ["vibration.phi=-1", "integrator.dt=3.17", "vibration.frequency=0.1", "run.steps=1",
           "output.series_interval=-1", "particles.lattice.counts=[0,1,1]", "materials.bed.density=-5",
           "vibration.frequency=100 Hz", "walls.top.z=1e-5", "integrator.kind=leapfrog",
           "particles.from_run=/no/such/file.h5", "run.periods=-1"]
    missing = [s for s in bad if "(--set)" not in message_of(s)]
    expect(not missing, f"no (--set) origin in the messages for {missing}")


# --- numbers as asked -------------------------------------------------------------------------

@check("phi_as_given", "the file's phi attribute reads 16.999999999999996 for phi = 17")
def _():
    with h5py.File(short_paper_run(snapshots=False)) as f:
        phi = float(f.attrs["phi"])
    expect(phi == 17.0, f"phi = {phi!r}")


@check("ends_at_asked_time", "runs end past the asked time (0.000500009 s for 0.05 periods)")
def _():
    d = fresh("end_time")
    r = dem("run", PAPER, "--set", "run.periods=0.05", "--out", d / "run.h5")
    expect(r.returncode == 0, r.stderr.strip())
    with h5py.File(d / "run.h5") as f:
        t = f["series/t"][:]
    # The end time is periods / frequency, 0.05 / 100 Hz, in double precision.
    expect(t[-1] == 0.05 / 100.0 or t[-1] == 0.05 * (1.0 / 100.0), f"the run ended at {t[-1]!r} s")


@check("samples_on_grid", "sample times are off their grid")
def _():
    with h5py.File(short_paper_run(snapshots=False)) as f:
        t = f["series/t"][:]
    grid = np.arange(len(t)) * 1e-4
    off = np.flatnonzero(t != grid)
    expect(off.size == 0, f"{off.size} of {len(t)} sample times are not k * 1e-4 s exactly (first: t[{off[0] if off.size else 0}] = {t[off[0]] if off.size else 0!r})")


@check("kill9_loses_little", "a kill -9 loses up to one period of work (the default checkpoint interval)")
def _():
    # By default: dem run checkpoints every 60 s of wall time (whatever the bed's size)...
    default = re.search(r"--checkpoint-every\s+\S*?=(\d+)", dem("run", "--help").stdout)
    expect(default is not None and 0 < int(default.group(1)) <= 60,
           f"no wall-clock checkpoint by default: {default.group(0) if default else 'no --checkpoint-every'}")
    # ... and the mechanism, with a second instead of a minute: a kill -9 after 5 s.
    d = fresh("kill9")
    out = d / "run.h5"
    p = subprocess.Popen([str(EXE), "run", PAPER, "--set", "run.periods=1", "--checkpoint-every", "1", "--quiet",
                          "--out", out], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(5.0)
    expect(p.poll() is None, f"the run ended early: {p.stderr.read().strip()[-300:]}")
    p.send_signal(signal.SIGKILL)
    p.wait()
    with h5py.File(out) as f:
        slot = f["checkpoint"].attrs["latest"]
        t_ckpt = float(f[f"checkpoint/{int(slot)}/run"].attrs["time"])
        samples = len(f["series/t"])
    expect(t_ckpt > 0.0, f"after 5 s of running the latest checkpoint is at t = {t_ckpt} s ({samples} samples)")
    r = dem("run", "--resume", out, "--set", f"run.time={t_ckpt + 2e-4}")
    expect(r.returncode == 0, r.stderr.strip()[-300:])
    expect(not re.search(r"resumed at t = 0 s", r.stdout), f"resume says: {r.stdout}")


@check("hybrid_counts_ballistic", "the hybrid run reports particle-steps/s without its ballistic steps")
def _():
    d = fresh("hybrid_speed")
    gas = SRC / "data/scenes/granular_gas.toml"
    r = dem("run", gas, "--set", "integrator.kind=hybrid", "--set", "run.periods=0.2", "--out", d / "h.h5")
    expect(r.returncode == 0, r.stderr.strip()[-300:])
    with h5py.File(d / "h.h5") as f:
        n = int(f.attrs["n_particles"])
        steps = float(f.attrs["integrator_macro_steps"])
        integrated = float(f.attrs["integrator_particle_steps"])
    m = re.search(r"([0-9.e+]+) particle-steps/s", r.stdout)
    wall = re.search(r"wall time ([0-9.]+) s", r.stdout)
    expect(m and wall, f"no speed line: {r.stdout}")
    reported = float(m.group(1)) * float(wall.group(1))
    # Every particle advances over every macro step, integrated or flown ballistically: the
    # reported rate times the wall time is N x macro steps (to the 3 digits printed).
    expect(abs(reported / (n * steps) - 1.0) < 0.02 and integrated < 0.98 * n * steps,
           f"reported {reported:.4g} particle-steps, N x steps = {n * steps:.4g}, integrated {integrated:.4g}")


@check("version", "no --version")
def _():
    r = dem("--version")
    expect(r.returncode == 0 and re.search(r"dem \d+\.\d+\.\d+", r.stdout), f"{r.returncode}: {r.stdout}{r.stderr}")


# --- scripting and feeding it ---------------------------------------------------------------

@check("python_reader", "no Python reader")
def _():
    h5 = short_paper_run()
    code = (f"import sys; sys.path.insert(0, r'{SRC / 'python'}'); import dem_h5\n"
            f"with dem_h5.open_run(r'{h5}') as run:\n"
            "    s = run.series(); e = run.events()\n"
            "    print(len(s), len(e), len(run.bonds_at(s['t'].iloc[-1])), int(s['bond_count'].iloc[-1]))\n")
    r = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=120)
    expect(r.returncode == 0, f"{r.stderr.strip()[-300:]}")
    n_series, n_events, bonds_end, bond_count_end = map(int, r.stdout.split())
    with h5py.File(h5) as f:
        expect(n_series == len(f["series/t"]) and n_events == len(f["events/t"]), "lengths differ from h5py's")
    expect(bonds_end == bond_count_end, f"bonds_at(end) has {bonds_end} bonds, /series/bond_count {bond_count_end}")


@check("import_lammps_csv", "particles only from a lattice or an inline list: a poured packing cannot be used")
def _():
    d = fresh("import_csv")
    # Two particles of the paper's bed material resting apart on the wall.
    (d / "bed.csv").write_text("x,y,z,material\n2e-4,2e-4,5e-5,bed\n6e-4,6e-4,5e-5,bed\n")
    scene = (PAPER.read_text().split("[particles.lattice]")[0] +
             '[particles]\nfrom_file = "bed.csv"\n[integrator]\nkind = "fixed"\n[run]\ntime = 1e-4\n'
             '[output]\nseries_interval = 1e-5\n')
    scene = scene.replace('[materials.agglomerate]', '[materials.unused]')
    (d / "bed.toml").write_text(scene)
    r = dem("run", d / "bed.toml", "--out", d / "bed.h5")
    expect(r.returncode == 0, f"a CSV import: exit {r.returncode}: {r.stderr.strip()[-300:]}")
    with h5py.File(d / "bed.h5") as f:
        expect(int(f.attrs["n_particles"]) == 2, "not 2 particles")


@check("output_md_count", "docs/output.md says 4129 particles for the paper's scene")
def _():
    text = (SRC / "docs/output.md").read_text()
    expect("4129" not in text, "docs/output.md still says 4129")


@check("tutorial", "no tutorial")
def _():
    expect((SRC / "docs/tutorial.md").exists(), "no docs/tutorial.md")


def main():
    WORK.mkdir(parents=True, exist_ok=True)
    failed = 0
    for name, why, fn in CHECKS:
        if ONLY and name not in ONLY:
            continue
        t0 = time.time()
        try:
            fn()
            print(f"PASS {name} ({time.time() - t0:.1f} s): {why}")
        except Failed as e:
            failed += 1
            print(f"FAIL {name}: {why}: {e}")
        except Exception as e:  # a crash of the check is a failure of the behaviour it checks
            failed += 1
            print(f"FAIL {name}: {why}: {type(e).__name__}: {e}")
        sys.stdout.flush()
    print(f"{len(CHECKS) - failed if not ONLY else '-'} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
