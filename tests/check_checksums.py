#!/usr/bin/env python3
"""Checksums on the raw data of a run file, `dem verify`, and `dem run --resume` refusing a
damaged file (docs/output.md, "Checksums and dem verify").

usage: check_checksums.py MODE RUN.h5 WORK_DIR [DATASET]
  intact   RUN.h5 verifies (exit 0, every dataset counted, all checksums match), and a copy
           of it resumes and verifies again
  damage   a copy with one byte of DATASET's raw data flipped: `dem verify` exits 1 naming
           DATASET, `dem run --resume` exits 2 naming it and leaves the copy byte for byte
           as it was
  index    a copy whose chunk index puts DATASET's first chunk outside the dataset (it then
           reads as zeros without an error): `dem verify` exits 1 naming DATASET
  layout   every non-empty dataset is chunked with the Fletcher32 filter, and h5dump reads
           the whole file
  input    a missing file, a directory, a text file and an HDF5 file not written by dem:
           exit 2 with a message naming the file
  older    a copy rewritten without the filter (as an older dem wrote it) verifies with
           "no checksums"
The `dem` program is $DEM_EXE. RUN.h5 is a short paper run with snapshots
(tests/CMakeLists.txt).
"""
import os
import shutil
import struct
import subprocess
import sys

import h5py
import numpy as np

DEM = os.environ["DEM_EXE"]
EXTEND = ["--set", "run.periods=0.03"]  # the run is 0.02 periods: a resume that is not refused writes


def dem(*args):
    return subprocess.run([DEM, *args], capture_output=True, text=True, timeout=600)


def datasets(path):
    """Every dataset of the file: name -> (shape, chunks, fletcher32)."""
    found = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                found["/" + name] = (obj.shape, obj.chunks, obj.fletcher32)
        f.visititems(visit)
    return found


def raw_data_address(path, name):
    """File offset of the dataset's first stored byte, from its own storage address."""
    with h5py.File(path, "r") as f:
        ds = f[name]
        if ds.chunks is not None:
            info = ds.id.get_chunk_info(0)
            return info.byte_offset, info.size
        return ds.id.get_offset(), ds.id.get_storage_size()


def intact(run, work):
    result = dem("verify", run)
    print(result.stdout, result.stderr, end="")
    assert result.returncode == 0, f"dem verify exit {result.returncode}"
    expected = len(datasets(run))
    assert f"{run}: {expected} datasets," in result.stdout, f"expected {expected} datasets counted"
    assert "all checksums match" in result.stdout and "(complete = 1)" in result.stdout
    copy = os.path.join(work, "intact_resumed.h5")
    shutil.copyfile(run, copy)
    resumed = dem("run", "--resume", copy, *EXTEND, "--quiet")
    assert resumed.returncode == 0, f"resume of the intact copy: exit {resumed.returncode}\n{resumed.stderr}"
    again = dem("verify", copy)
    print(again.stdout, again.stderr, end="")
    assert again.returncode == 0 and "all checksums match" in again.stdout, "the resumed file does not verify"


def damage(run, work, name):
    copy = os.path.join(work, "damaged_" + name.strip("/").replace("/", "_") + ".h5")
    shutil.copyfile(run, copy)
    offset, size = raw_data_address(copy, name)
    with h5py.File(copy, "r") as f:
        first = f[name][()].reshape(-1)[:1].astype(f[name].dtype.newbyteorder("<")).tobytes()
    with open(copy, "r+b") as out:
        out.seek(offset)
        stored = out.read(len(first))
        # The address is the dataset's: its first stored bytes are its first value.
        assert stored == first, f"{name}: bytes at {offset} are {stored!r}, the first value is {first!r}"
        flip = offset + len(first) - 1  # the top byte of the first value: one bit flipped
        out.seek(flip)
        byte = out.read(1)[0]
        out.seek(flip)
        out.write(bytes([byte ^ 0x01]))
    print(f"{name}: flipped bit 0 of byte {flip} (raw data at {offset}, {size} bytes)")
    before = open(copy, "rb").read()

    verify = dem("verify", copy)
    print("dem verify:", verify.returncode, verify.stdout, verify.stderr, end="")
    assert verify.returncode == 1, f"dem verify exit {verify.returncode}, expected 1"
    assert f"{name}: checksum mismatch" in verify.stderr, "dem verify does not name the damaged dataset"

    resume = dem("run", "--resume", copy, *EXTEND, "--quiet")
    print("dem run --resume:", resume.returncode, resume.stderr, end="")
    assert resume.returncode == 2, f"dem run --resume exit {resume.returncode}, expected 2"
    assert f"cannot resume {copy}: {name}: checksum mismatch" in resume.stderr, "--resume does not name it"
    assert open(copy, "rb").read() == before, "--resume modified the damaged file"


def index(run, work, name):
    """The chunk index has no checksum: move the dataset's first chunk, in its B-tree key, to
    a position outside the dataset. HDF5 then reads fill values (zeros) there without an
    error; `dem verify` must still find it."""
    copy = os.path.join(work, "index_" + name.strip("/").replace("/", "_") + ".h5")
    shutil.copyfile(run, copy)
    with h5py.File(copy, "r") as f:
        ds = f[name]
        assert ds.ndim == 1, "a 1-D dataset"
        values = ds[()]
        info = ds.id.get_chunk_info(0)
        chunk = ds.chunks[0]
    # A version 1 B-tree key of a 1-D chunked dataset: chunk size (uint32), filter mask
    # (uint32), the chunk's offset in the dataset and 0 for the element (uint64 each), then
    # the chunk's address (uint64).
    key = struct.pack("<IIQQQ", info.size, info.filter_mask, 0, 0, info.byte_offset)
    data = open(copy, "rb").read()
    at = data.find(key)
    assert at >= 0 and data.find(key, at + 1) < 0, f"{name}: its B-tree key is not found once"
    moved = struct.pack("<Q", 4 * chunk)  # a chunk boundary past the dataset's extent
    with open(copy, "r+b") as out:
        out.seek(at + 8)
        out.write(moved)
    with h5py.File(copy, "r") as f:
        silent = f[name][()]
    assert np.any(values != 0) and not np.any(silent), f"{name}: h5py does not read zeros: {silent}"
    print(f"{name}: first chunk moved to offset {4 * chunk} in its B-tree key at byte {at}; "
          f"h5py reads {silent.tolist()} instead of {values.tolist()}")
    verify = dem("verify", copy)
    print("dem verify:", verify.returncode, verify.stderr, end="")
    assert verify.returncode == 1, f"dem verify exit {verify.returncode}, expected 1"
    assert f"{name}: the chunk index is damaged" in verify.stderr, "dem verify does not name the dataset"


def layout(run, work):
    found = datasets(run)
    assert found, "no datasets"
    for name, (shape, chunks, fletcher32) in found.items():
        if np.prod(shape) > 0:
            assert chunks is not None, f"{name} is not chunked"
            assert fletcher32, f"{name} has no Fletcher32 filter"
    assert any(n.startswith("/snapshots/") for n in found), "the run wrote no snapshots"
    dump = subprocess.run(["h5dump", run], capture_output=True, text=True, timeout=600)
    assert dump.returncode == 0, f"h5dump exit {dump.returncode}: {dump.stderr[:500]}"
    assert dump.stdout.count("DATASET ") == len(found), "h5dump did not list every dataset"
    print(f"{len(found)} datasets, every non-empty one chunked with Fletcher32; h5dump reads the file")


def bad_input(run, work):
    text = os.path.join(work, "not_hdf5.h5")
    with open(text, "w") as f:
        f.write("not an HDF5 file\n")
    foreign = os.path.join(work, "foreign.h5")
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3.0)
    cases = {
        os.path.join(work, "missing.h5"): "no such file",
        work: "not a regular file",
        text: "not an HDF5 file",
        foreign: "not a dem run file (no root attribute 'scene')",
    }
    for path, reason in cases.items():
        result = dem("verify", path)
        print(result.returncode, result.stderr, end="")
        assert result.returncode == 2, f"{path}: exit {result.returncode}, expected 2"
        assert f"{path}: {reason}" in result.stderr, f"{path}: message {result.stderr!r}"
        resume = dem("run", "--resume", path, "--quiet")
        assert resume.returncode == 2 and f"cannot resume {path}: {reason}" in resume.stderr, resume.stderr


def older(run, work):
    """The file as a dem without checksums wrote it: the same datasets, chunked, no filter."""
    copy = os.path.join(work, "older.h5")
    with h5py.File(run, "r") as src, h5py.File(copy, "w", libver=("v108", "v108")) as dst:
        def copy_attrs(a, b):
            for k, v in a.attrs.items():
                b.attrs[k] = v

        copy_attrs(src, dst)

        def visit(name, obj):
            if isinstance(obj, h5py.Group):
                copy_attrs(obj, dst.require_group(name))
            else:
                ds = dst.create_dataset(name, data=obj[()], chunks=obj.chunks, maxshape=obj.maxshape)
                copy_attrs(obj, ds)
        src.visititems(visit)
    assert not any(fl for (_, _, fl) in datasets(copy).values())
    result = dem("verify", copy)
    print(result.stdout, result.stderr, end="")
    assert result.returncode == 0, f"exit {result.returncode}"
    assert "no checksums: written by an older dem; read back whole" in result.stdout


def main():
    mode, run, work = sys.argv[1:4]
    os.makedirs(work, exist_ok=True)
    modes = {"intact": intact, "layout": layout, "input": bad_input, "older": older}
    if mode == "damage":
        damage(run, work, sys.argv[4])
    elif mode == "index":
        index(run, work, sys.argv[4])
    else:
        modes[mode](run, work)


if __name__ == "__main__":
    main()
