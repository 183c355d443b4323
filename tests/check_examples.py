#!/usr/bin/env python3
"""Run every script in examples/ on a run file and check what each one writes.

    check_examples.py RUN.h5 OUT_DIR

Each example's docstring has a usage line `examples/NAME.py RUN.h5 OUT.EXT ...`; the script
is run as `NAME.py RUN.h5 OUT_DIR/NAME.EXT` from OUT_DIR and must exit 0 and write a
non-empty OUT_DIR/NAME.EXT. A PNG must read back with matplotlib at the size its
docstring states ("W x H pixels"). Nothing may appear in the source tree (the scripts
write only where told). Exit status 0 if every example passes, 1 otherwise.
"""
import ast
import os
import re
import subprocess
import sys

import matplotlib.image

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(REPO, "examples")


def source_tree_files():
    """Every file of the source tree except build folders and .git."""
    found = set()
    for root, dirs, files in os.walk(REPO):
        dirs[:] = [d for d in dirs if not (d.startswith("build") or d == ".git")]
        found.update(os.path.join(root, f) for f in files)
    return found


def check_example(script, run_path, out_dir):
    """The failures of one example (empty if it passes)."""
    name = os.path.splitext(os.path.basename(script))[0]
    with open(script) as source:
        doc = ast.get_docstring(ast.parse(source.read())) or ""
    usage = re.search(rf"examples/{name}\.py RUN\.h5 OUT\.(\w+)", doc)
    if not usage:
        return [f"{name}: no usage line 'examples/{name}.py RUN.h5 OUT.EXT' in the docstring"]
    out = os.path.join(out_dir, f"{name}.{usage.group(1)}")
    if os.path.exists(out):
        os.remove(out)
    result = subprocess.run([sys.executable, script, run_path, out], cwd=out_dir,
                            capture_output=True, text=True, timeout=300)
    if result.returncode != 0:
        return [f"{name}: exit status {result.returncode}\n{result.stdout}{result.stderr}"]
    if not os.path.isfile(out) or os.path.getsize(out) == 0:
        return [f"{name}: {out} missing or empty"]
    failures = []
    if out.endswith(".png"):
        size = re.search(r"(\d+) x (\d+) pixels", doc)
        image = matplotlib.image.imread(out)
        if not size:
            failures.append(f"{name}: the docstring does not state the PNG's size ('W x H pixels')")
        elif image.shape[:2] != (int(size.group(2)), int(size.group(1))):
            failures.append(f"{name}: {out} is {image.shape[1]} x {image.shape[0]} pixels, "
                            f"the docstring says {size.group(1)} x {size.group(2)}")
        elif image[..., :3].std() == 0:
            failures.append(f"{name}: {out} is a blank image")
    print(f"{name}: {out}, {os.path.getsize(out)} bytes; {result.stdout.strip().splitlines()[0][:150]}")
    return failures


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    run_path, out_dir = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    os.makedirs(out_dir, exist_ok=True)
    scripts = sorted(os.path.join(EXAMPLES, f) for f in os.listdir(EXAMPLES) if f.endswith(".py"))
    before = source_tree_files()
    failures = [] if scripts else ["examples/ holds no script"]
    for script in scripts:
        failures += check_example(script, run_path, out_dir)
    new = sorted(source_tree_files() - before)
    if new:
        failures.append(f"files written into the source tree: {new}")
    for message in failures:
        print("FAIL:", message)
    print(f"{len(scripts)} examples, {len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
