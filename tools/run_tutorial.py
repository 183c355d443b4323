#!/usr/bin/env python3
"""Runs every command of docs/tutorial.md, in order, in a folder of its own, and checks what
each step says it makes; with --figures DIR, copies the tutorial's figures there (that is how
docs/figures/tutorial_*.png are made: `tools/run_tutorial.py --figures docs/figures`).

    tools/run_tutorial.py [--dem build/tools/dem] [--work DIR] [--figures DIR]

The tutorial's commands are the lines of its ```sh blocks and its ```python blocks; a block
opened with ```sh setup is the one-time setup (install and build), not run here: the test suite
that runs this script was built by it. Paths in the commands are written from the repository root (build/tools/dem,
data/..., tools/..., examples/...); they are mapped to this checkout, and the commands run in
the work folder, so nothing is written into the repository. Exit status 0 if every command
succeeded and every file the tutorial names was made, 1 otherwise.
"""
import argparse
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent
TUTORIAL = SRC / "docs/tutorial.md"
# Files the tutorial's commands make, whose copies are the tutorial's figures in docs/figures/.
FIGURES = {"cluster.png": "tutorial_cluster.png", "agglomerate.png": "tutorial_agglomerate.png"}


def commands(text):
    """The tutorial's runnable blocks, in order: each line of a ```sh block (blocks with a
    second word, such as ```sh setup, excluded) as a shell command, each ```python block as one
    Python program."""
    out, block, kind = [], None, None
    for line in text.splitlines():
        fence = re.match(r"^```(\S*)\s*(\S*)", line)
        if fence and block is None:
            block, kind = [], (fence.group(1) if not fence.group(2) else None)
            continue
        if fence:
            if kind == "sh":
                out += [("sh", c.strip()) for c in block if c.strip() and not c.lstrip().startswith("#")]
            elif kind == "python":
                out.append(("python", "\n".join(block)))
            block = None
            continue
        if block is not None:
            block.append(line)
    return out


def localised(command, dem):
    """The command with the repository's paths mapped to this checkout."""
    words = shlex.split(command)
    mapped = []
    for w in words:
        if w == "build/tools/dem":
            mapped.append(str(dem))
        elif re.match(r"^(data|tools|examples|python)/", w):
            mapped.append(str(SRC / w))
        elif w == "python3":
            mapped.append("/usr/bin/python3" if Path("/usr/bin/python3").exists() else sys.executable)
        else:
            mapped.append(w)
    return mapped


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dem", default=str(SRC / "build/tools/dem"), help="the dem program")
    ap.add_argument("--work", default=None, help="work folder (default: a new one under /tmp)")
    ap.add_argument("--figures", default=None, help="copy the tutorial's figures into this folder")
    args = ap.parse_args()
    dem = Path(args.dem).resolve()
    work = Path(args.work) if args.work else Path(f"/tmp/dem_tutorial_{os.getpid()}")
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    cmds = commands(TUTORIAL.read_text())
    if not cmds:
        print(f"{TUTORIAL}: no commands found", file=sys.stderr)
        return 1
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    start = time.time()
    python = "/usr/bin/python3" if Path("/usr/bin/python3").exists() else sys.executable
    for k, (kind, c) in enumerate(cmds, 1):
        t0 = time.time()
        if kind == "sh":
            argv, shown = localised(c, dem), c
        else:  # a Python block, with the tree's python/ on the path as the block's first line puts it
            argv, shown = [python, "-c", c], "python: " + c.splitlines()[-1].strip()
            env["PYTHONPATH"] = str(SRC / "python")
        r = subprocess.run(argv, cwd=work, capture_output=True, text=True, env=env, timeout=900)
        print(f"[{k}/{len(cmds)}] {shown}  ->  exit {r.returncode} ({time.time() - t0:.1f} s)")
        if r.returncode != 0:
            print(r.stdout[-2000:], r.stderr[-2000:], sep="\n", file=sys.stderr)
            return 1
    missing = [name for name in FIGURES if not (work / name).exists() or (work / name).stat().st_size == 0]
    if missing:
        print(f"the tutorial's commands did not make {missing}", file=sys.stderr)
        return 1
    print(f"tutorial: {len(cmds)} commands in {time.time() - start:.0f} s, in {work}")
    if args.figures:
        dest = Path(args.figures)
        dest.mkdir(parents=True, exist_ok=True)
        for name, target in FIGURES.items():
            shutil.copyfile(work / name, dest / target)
            print(f"wrote {dest / target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
