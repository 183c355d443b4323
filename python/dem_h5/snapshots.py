"""Particle snapshots: the groups of /snapshots, each read whole into numpy arrays."""
from dataclasses import dataclass, field

import numpy as np

from .values import attributes, read_datasets


@dataclass
class Snapshot:
    """One /snapshots group.

    `data` holds every dataset of the group (position, velocity, type and whatever else
    the writer added), rows in particle id order; `snap["position"]` and `snap.position`
    both give it. `t` is the snapshot's exact time (s), `attrs` every attribute of the
    group, `dataset_attrs[name]` the dataset's own attributes (units, description).
    """

    index: int
    name: str
    t: float
    data: dict
    attrs: dict
    dataset_attrs: dict = field(repr=False)

    def __getitem__(self, name):
        return self.data[name]

    def __getattr__(self, name):
        # Only reached for names that are not fields: the datasets.
        data = self.__dict__.get("data", {})
        if name in data:
            return data[name]
        raise AttributeError(f"snapshot {self.__dict__.get('name')} has no dataset or field '{name}'")

    def __contains__(self, name):
        return name in self.data

    def keys(self):
        return self.data.keys()

    @property
    def units(self):
        """units[name]: the `units` attribute of each dataset."""
        return {name: a.get("units") for name, a in self.dataset_attrs.items()}


def snapshot_names(group):
    """The snapshot group names in the order written (the counter in the name)."""
    return sorted(group.keys(), key=int)


def nearest_index(times, t):
    """Index of the time nearest t; on an exact tie, the earlier one."""
    # argmin returns the first of equal minima, and the times are in increasing order.
    return int(np.argmin(np.abs(np.asarray(times) - t)))


def read_snapshot(group, index, name):
    data, dataset_attrs = read_datasets(group)
    attrs = attributes(group)
    return Snapshot(index=index, name=name, t=attrs["t"], data=data, attrs=attrs,
                    dataset_attrs=dataset_attrs)
