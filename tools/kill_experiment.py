#!/usr/bin/python3
"""Kill `dem run` with SIGKILL at random moments and check that each file reads back whole.

The measurement behind docs/reliability.md ("Crash safety: why a writer process"). The run
is the paper's bed at 8 x 8 x 8 with a sample (and a flush) every 6 steps and a snapshot
every 32, so that much of the run is spent writing. Each kill lands at a uniformly random
moment between 0.1 and 0.6 s after the start; the output is then read in a fresh h5py
process (every /series, /events, snapshot and checkpoint dataset, whole), so that a reader
crash counts as a damaged file instead of ending the experiment.

    /usr/bin/python3 tools/kill_experiment.py build/tools/dem 300            # kill dem (the simulation)
    /usr/bin/python3 tools/kill_experiment.py build/tools/dem 300 --group    # kill its process group
    /usr/bin/python3 tools/kill_experiment.py build/tools/dem 300 --writer   # kill the writer too

The writer process is in a process group of its own, so --group (what `kill -9 -PGID` of
the job does) reaches only the simulation; --writer kills the simulation and its writer at
once (what a kill of a whole cgroup or the machine going down does). The script reads dem's
output to its end before checking the file, which also waits for the writer to finish (it
holds the pipe).
"""
import argparse
import collections
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

SCENE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "scenes", "paper.toml")
SETTINGS = ["particles.lattice.counts=[8,8,8]", "domain.x_length=8e-4", "domain.y_length=8e-4",
            "particles.agglomerate.centre_index=[4,4,4]", "output.series_interval=2e-7",
            "output.snapshot_interval=1e-6", "run.periods=1"]

CHECK = r"""
import sys, h5py
path = sys.argv[1]
try:
    with h5py.File(path, "r") as f:
        def whole(group):
            lengths = set()
            for name in group:
                lengths.add(group[name].shape[0] if group[name].shape else 0)
                group[name][()]
            return lengths
        series, events = whole(f["series"]), whole(f["events"])
        for name in f.get("snapshots", {}):
            s = f["snapshots"][name]
            s.attrs["t"]
            whole(s)
        if "checkpoint" in f and "latest" in f["checkpoint"].attrs:
            slot = f["checkpoint"][str(f["checkpoint"].attrs["latest"])]
            for part in slot.values():
                dict(part.attrs)
                whole(part)
        complete = int(f.attrs["complete"])
        print("whole" if len(series) == 1 and len(events) == 1 else "series or events of unequal length",
              "complete" if complete == 1 else "incomplete")
except Exception as e:
    print("damaged:", type(e).__name__, str(e)[:80])
"""


def writer_pids(pid):
    """The children of dem (its writer), from /proc."""
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(c) for c in f.read().split()]
    except OSError:
        return []


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dem")
    parser.add_argument("kills", type=int)
    who = parser.add_mutually_exclusive_group()
    who.add_argument("--group", action="store_true", help="kill dem's process group (kill -9 -PGID)")
    who.add_argument("--writer", action="store_true", help="kill dem and its writer process at once")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    random.seed(args.seed)
    outcomes = collections.Counter()
    with tempfile.TemporaryDirectory(prefix="dem_kill_") as tmp:
        out = os.path.join(tmp, "killed.h5")
        command = [args.dem, "run", SCENE, "--quiet", "--out", out]
        for s in SETTINGS:
            command += ["--set", s]
        for _ in range(args.kills):
            for leftover in (out, out + ".damaged"):
                if os.path.exists(leftover):
                    os.remove(leftover)
            p = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
            time.sleep(random.uniform(0.1, 0.6))
            if args.group:
                os.killpg(p.pid, signal.SIGKILL)
            elif args.writer:
                children = writer_pids(p.pid)
                p.send_signal(signal.SIGKILL)
                for pid in children:
                    os.kill(pid, signal.SIGKILL)
            else:
                p.send_signal(signal.SIGKILL)
            p.communicate()
            if p.returncode != -signal.SIGKILL:
                outcomes["finished before the kill"] += 1
                continue
            if not os.path.exists(out):
                outcomes["no file yet"] += 1
                continue
            r = subprocess.run([sys.executable, "-c", CHECK, out], capture_output=True, text=True)
            outcome = r.stdout.strip() or f"damaged: the reader crashed (status {r.returncode})"
            outcomes[outcome[:90]] += 1
    for outcome, n in outcomes.most_common():
        print(f"{n:5d}  {outcome}")


if __name__ == "__main__":
    main()
