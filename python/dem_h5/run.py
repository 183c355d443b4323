"""A dem run file opened for reading: the Run object behind dem_h5.open_run()."""
import os
import tomllib

import h5py
import numpy as np
import pandas as pd

from . import bonds as bond_replay
from .checkpoint import read_checkpoint
from .errors import DemFileError
from .snapshots import nearest_index, read_snapshot, snapshot_names
from .values import attributes, dataset_value

# What every dem run file has from its creation on (docs/output.md): a file without them
# was not written by dem.
REQUIRED_ROOT_ATTRIBUTES = ("scene", "version", "n_particles", "n0", "d", "complete")
REQUIRED_GROUPS = ("series", "events")
EVENT_COLUMNS = ("t", "i", "j", "kind", "overlap", "normal_velocity")
EVENT_KINDS = ("formed", "ruptured")  # /events/kind 0 and 1
# /series columns put first; the others follow in the file's (alphabetical) order.
LEADING_SERIES = ("t", "t_star")


def open_run(path):
    """Open a dem run file read-only; use it as a context manager, which closes it.

    Raises FileNotFoundError for a missing file and DemFileError for a file that is not
    HDF5 or not a dem run file; both name the file.
    """
    return Run(path)


class Run:
    """A dem run file (layout: docs/output.md), read on demand into numpy and pandas."""

    def __init__(self, path):
        self.path = os.fspath(path)
        if not os.path.exists(self.path):
            raise FileNotFoundError(f"{self.path}: no such file (expected a dem run file)")
        try:
            self._file = h5py.File(self.path, "r")
        except OSError as exc:
            raise DemFileError(self.path, f"not a readable HDF5 file ({exc})") from None
        try:
            self._check_layout()
            self.attrs = attributes(self._file)
            self.scene_text = self.attrs["scene"]
            self.scene = tomllib.loads(self.scene_text)
        except tomllib.TOMLDecodeError as exc:
            self._file.close()
            raise DemFileError(self.path, f"the 'scene' attribute is not TOML ({exc})") from None
        except BaseException:
            self._file.close()
            raise
        self._events = None

    def _check_layout(self):
        missing = [f"root attribute '{a}'" for a in REQUIRED_ROOT_ATTRIBUTES
                   if a not in self._file.attrs]
        missing += [f"group /{g}" for g in REQUIRED_GROUPS
                    if not isinstance(self._file.get(g), h5py.Group)]
        if missing:
            raise DemFileError(self.path, "not a dem run file (docs/output.md): no " + ", no ".join(missing))

    # --- opening and closing -------------------------------------------------------------
    def close(self):
        self._file.close()

    @property
    def closed(self):
        return not self._file.id.valid

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        state = "closed" if self.closed else f"{self.n_particles} particles, complete={self.complete}"
        return f"<dem_h5.Run {self.path}: {state}>"

    def _group(self, name):
        if self.closed:
            raise ValueError(f"{self.path}: the run file is closed")
        return self._file[name]

    # --- root attributes -----------------------------------------------------------------
    @property
    def complete(self):
        """True if the run reached its end time and the file was closed normally."""
        return self.attrs["complete"] == 1

    @property
    def d(self):
        """Reference diameter (m)."""
        return self.attrs["d"]

    @property
    def n0(self):
        """Number of agglomerate particles N0."""
        return self.attrs["n0"]

    @property
    def n_particles(self):
        return self.attrs["n_particles"]

    @property
    def period(self):
        """Vibration period T = 1 / frequency (s); NaN if the file has no frequency."""
        return 1.0 / self.attrs["frequency"] if "frequency" in self.attrs else float("nan")

    @property
    def version(self):
        return self.attrs["version"]

    # --- /series -------------------------------------------------------------------------
    def series(self):
        """DataFrame with one column per /series dataset, one row per sample.

        df.attrs["units"][column] and df.attrs["descriptions"][column] are the datasets'
        `units` and `description` attributes.
        """
        group = self._group("series")
        names = [n for n in LEADING_SERIES if n in group]
        names += [n for n in group if n not in LEADING_SERIES]
        columns = {n: dataset_value(group[n]) for n in names}
        lengths = {n: len(v) for n, v in columns.items()}
        if len(set(lengths.values())) > 1:
            raise DemFileError(self.path, f"/series datasets differ in length: {lengths}")
        df = pd.DataFrame(columns)
        df.attrs["units"] = {n: attributes(group[n]).get("units") for n in names}
        df.attrs["descriptions"] = {n: attributes(group[n]).get("description") for n in names}
        return df

    # --- /events -------------------------------------------------------------------------
    def _event_arrays(self):
        if self._events is None:
            group = self._group("events")
            missing = [c for c in EVENT_COLUMNS if c not in group]
            if missing:
                raise DemFileError(self.path, f"/events has no dataset {', '.join(missing)}")
            arrays = {c: dataset_value(group[c]) for c in EVENT_COLUMNS}
            bad = np.setdiff1d(arrays["kind"], np.arange(len(EVENT_KINDS)))
            if len(bad):
                raise DemFileError(self.path, f"/events/kind holds {bad.tolist()}, expected 0 or 1")
            self._events = arrays
        return self._events

    def events(self):
        """DataFrame of the bond events: t, i, j, kind ("formed"/"ruptured"), overlap,
        normal_velocity; every dataset of /events, one row per event, in the log's order.

        `kind` is categorical; its codes are the stored values (0 formed, 1 ruptured).
        df.attrs["units"] and df.attrs["descriptions"] as for series().
        """
        arrays = dict(self._event_arrays())
        group = self._group("events")
        extra = [n for n in group if n not in EVENT_COLUMNS]
        arrays.update({n: dataset_value(group[n]) for n in extra})
        arrays["kind"] = pd.Categorical.from_codes(arrays["kind"].astype(np.int8), categories=EVENT_KINDS)
        df = pd.DataFrame(arrays)
        names = list(EVENT_COLUMNS) + extra
        df.attrs["units"] = {n: attributes(group[n]).get("units") for n in names}
        df.attrs["descriptions"] = {n: attributes(group[n]).get("description") for n in names}
        return df

    # --- the bond network ----------------------------------------------------------------
    def bonds_at(self, t):
        """(M x 2) uint32 array of the pairs (i < j) bonded at time t (s), sorted: the
        pairs whose last event at or before t is "formed" (docs/output.md)."""
        e = self._event_arrays()
        return bond_replay.bonds_at(e["t"], e["i"], e["j"], e["kind"], t)

    def agglomerate_ids(self):
        """Sorted ids of the N0 agglomerate (cohesive) particles.

        From a snapshot's `type` and the scene's cohesive materials if the file has
        snapshots, else from the particles named in the event log (every agglomerate
        particle that touched another at t = 0 has a bond event); DemFileError if neither
        yields N0 particles.
        """
        if self.snapshot_count:
            cohesive = [k for k, m in enumerate(self.scene.get("materials", {}).values())
                        if m.get("cohesive", False)]
            types = dataset_value(self._group("snapshots")[snapshot_names(self._group("snapshots"))[0]]["type"])
            ids = np.flatnonzero(np.isin(types, cohesive))
            source = "the first snapshot's type"
        else:
            e = self._event_arrays()
            ids = np.union1d(e["i"], e["j"])
            source = "the particles of the event log"
        if len(ids) != self.n0:
            raise DemFileError(self.path, f"{source} gives {len(ids)} agglomerate particles, n0 is {self.n0}")
        return ids.astype(np.int64)

    def bond_graph(self, t):
        """networkx.Graph of the agglomerate particles (nodes: particle ids) and the bonds
        at time t (s). Clusters: networkx.connected_components(graph)."""
        import networkx as nx

        graph = nx.Graph()
        graph.add_nodes_from(self.agglomerate_ids().tolist())
        graph.add_edges_from(self.bonds_at(t).tolist())
        return graph

    def clusters(self, t):
        """The bonded clusters at time t (s), as sets of particle ids, largest first."""
        import networkx as nx

        return sorted(nx.connected_components(self.bond_graph(t)), key=lambda c: (-len(c), min(c)))

    # --- /snapshots ----------------------------------------------------------------------
    @property
    def snapshot_count(self):
        return len(self._group("snapshots")) if "snapshots" in self._group("/") else 0

    @property
    def snapshot_times(self):
        """numpy array of the snapshot times (s), in the order written; empty if none."""
        if not self.snapshot_count:
            return np.empty(0)
        group = self._group("snapshots")
        return np.array([group[n].attrs["t"] for n in snapshot_names(group)], dtype=np.float64)

    def snapshot(self, t=None, index=None):
        """The snapshot nearest time t (s; on a tie the earlier one), or number `index`
        (negative counts from the end), or, with neither, the last one: a Snapshot with
        every dataset of the group and its exact time `t`."""
        count = self.snapshot_count
        if count == 0:
            raise LookupError(f"{self.path}: the run wrote no snapshots (output.snapshot_interval)")
        if t is not None and index is not None:
            raise ValueError("snapshot(): give t or index, not both")
        if t is not None:
            index = nearest_index(self.snapshot_times, t)
        elif index is None:
            index = count - 1
        elif not -count <= index < count:
            raise IndexError(f"{self.path}: snapshot index {index} out of range ({count} snapshots)")
        index %= count
        group = self._group("snapshots")
        name = snapshot_names(group)[index]
        return read_snapshot(group[name], index, name)

    def snapshots(self):
        """Every snapshot, in the order written (a generator: one in memory at a time)."""
        for k in range(self.snapshot_count):
            yield self.snapshot(index=k)

    # --- /checkpoint ---------------------------------------------------------------------
    @property
    def checkpoint_slots(self):
        """The slots present under /checkpoint, e.g. [0, 1]; empty if there is none."""
        if "checkpoint" not in self._group("/"):
            return []
        return sorted(int(n) for n in self._group("checkpoint"))

    def checkpoint(self, slot=None):
        """The latest complete checkpoint (or the given slot) as a Checkpoint: its run,
        system and integrator groups as dicts of attributes and arrays."""
        if not self.checkpoint_slots:
            raise LookupError(f"{self.path}: no /checkpoint (the run stopped before its first one)")
        group = self._group("checkpoint")
        latest = attributes(group)["latest"]
        slot = latest if slot is None else slot
        if str(slot) not in group:
            raise LookupError(f"{self.path}: no checkpoint slot {slot} (slots {self.checkpoint_slots})")
        try:
            return read_checkpoint(group[str(slot)], slot, latest, f"/checkpoint/{slot}")
        except ValueError as exc:
            raise DemFileError(self.path, str(exc)) from None

    def checkpoint_attrs(self):
        """The attributes of the /checkpoint group itself (latest, description)."""
        return attributes(self._group("checkpoint"))
