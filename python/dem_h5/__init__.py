"""dem_h5: read a dem run file (docs/output.md) into numpy arrays and pandas DataFrames.

    import sys; sys.path.insert(0, "<repo>/python")
    import dem_h5
    with dem_h5.open_run("run.h5") as run:
        df = run.series()
        bonds = run.bonds_at(2e-4)

The API is documented in docs/python.md.
"""
from .checkpoint import Checkpoint
from .errors import DemFileError
from .run import EVENT_KINDS, Run, open_run
from .snapshots import Snapshot

__all__ = ["Checkpoint", "DemFileError", "EVENT_KINDS", "Run", "Snapshot", "open_run"]
