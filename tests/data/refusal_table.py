#!/usr/bin/env python3
"""The table of refused scenes in docs/reliability.md, from the files and the real messages.

Runs `dem run FILE` on every .toml file of tests/data/bad_scenes and tests/data/hostile, and
on a few paths that are not regular files (made in a temporary directory), and prints a
Markdown table: file, what is wrong (the file's `# why:` line), the key it must name (its
`# expect-key:` line), the exit status and the first line of the message dem printed.
With --write, replaces the table between the markers in docs/reliability.md instead.

    tests/data/refusal_table.py [--dem build/tools/dem] [--write]
"""
import argparse
import os
import pathlib
import shutil
import subprocess
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[2]
BEGIN = "<!-- refusal-table: begin (tests/data/refusal_table.py --write) -->"
END = "<!-- refusal-table: end -->"


def header(path):
    """(expect-key, why) from the first two lines, after a byte-order mark if any."""
    lines = path.read_bytes().removeprefix(b"\xef\xbb\xbf").split(b"\n", 2)
    key = lines[0].decode().removeprefix("# expect-key:").strip()
    why = lines[1].decode().removeprefix("# why:").strip()
    return key, why


def refuse(dem, scene, out, prefix=()):
    """Exit status and first line of the message of `dem run SCENE`."""
    if out.exists():
        out.unlink()
    result = subprocess.run([*prefix, dem, "run", str(scene), "--quiet", "--out", str(out)], cwd=ROOT,
                            capture_output=True, timeout=60)
    message = (result.stderr or result.stdout).decode("utf-8", "backslashreplace").strip().split("\n")[0]
    assert not out.exists(), f"{scene}: dem wrote {out}"
    return result.returncode, message.removeprefix("dem: ")


def cell(text):
    return text.replace("|", "\\|").replace("<", "&lt;").replace("\r", "\\r")


def rows(dem, scratch):
    out = scratch / "out.h5"
    for folder in ("bad_scenes", "hostile"):
        for path in sorted((ROOT / "tests" / "data" / folder).glob("*.toml")):
            key, why = header(path)
            status, message = refuse(dem, path.relative_to(ROOT), out)
            yield f"{folder}/{path.name}", why, key, status, message

    special = scratch / "special"
    special.mkdir()
    fifo = special / "fifo.toml"
    os.mkfifo(fifo)
    loop = special / "loop.toml"
    loop.symlink_to(loop)
    empty = special / "empty.toml"
    empty.touch()
    large = special / "large.toml"
    large.write_text("#" + "x" * (2 << 20) + "\n")
    unreadable = special / "unreadable.toml"
    shutil.copy(ROOT / "data" / "scenes" / "binary_collision.toml", unreadable)
    unreadable.chmod(0)
    cases = [
        (special, "a directory", ()),
        (pathlib.Path("/dev/zero"), "a character device that never ends", ()),
        (fifo, "a FIFO without a writer (open would block)", ()),
        (loop, "a symbolic link to itself", ()),
        (empty, "an empty file", ()),
        (large, "2 MiB, above the limit of 1 MiB", ()),
    ]
    if os.access(unreadable, os.R_OK) and shutil.which("setpriv"):  # root: read it as nobody
        scratch.chmod(0o777)
        special.chmod(0o777)
        cases.append((unreadable, "no read permission (run as nobody)",
                      ("setpriv", "--reuid=65534", "--regid=65534", "--clear-groups")))
    elif not os.access(unreadable, os.R_OK):
        cases.append((unreadable, "no read permission", ()))
    for path, why, prefix in cases:
        status, message = refuse(dem, path, out, prefix)
        shown = "/dev/zero" if path.parent == pathlib.Path("/dev") else f"(made) {path.relative_to(scratch)}"
        yield shown, why, "domain" if path == empty else "", status, message.replace(str(scratch) + "/", "")


def table(dem):
    lines = ["| file | what is wrong | key named | exit | message printed (first line) |",
             "| --- | --- | --- | --- | --- |"]
    with tempfile.TemporaryDirectory(prefix="dem_refusals_") as scratch:
        for name, why, key, status, message in rows(dem, pathlib.Path(scratch)):
            assert status == 2, f"{name}: exit status {status}: {message}"
            lines.append(f"| {cell(name)} | {cell(why)} | {cell(key) if key else '(none)'} | {status} | "
                         f"{cell(message)} |")
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dem", default=str(ROOT / "build" / "tools" / "dem"))
    parser.add_argument("--write", action="store_true", help="replace the table in docs/reliability.md")
    args = parser.parse_args()
    text = table(args.dem)
    if not args.write:
        print(text, end="")
        return
    doc = ROOT / "docs" / "reliability.md"
    old = doc.read_text()
    start, end = old.index(BEGIN) + len(BEGIN), old.index(END)
    doc.write_text(old[:start] + "\n" + text + old[end:])


if __name__ == "__main__":
    main()
