"""The /checkpoint slots: the state a run resumes from (docs/output.md, "/checkpoint")."""
from dataclasses import dataclass, field

import h5py

from .values import attributes, read_datasets


@dataclass
class Checkpoint:
    """One slot of /checkpoint, /checkpoint/<slot>.

    `groups[name]` (and the shortcuts `run`, `system`, `integrator`) is a dict with the
    group's attributes (scalars, as Python values) and its datasets (numpy arrays) under
    their HDF5 names; `dataset_attrs[group][name]` holds a dataset's units and description.
    `latest` is the slot the file marks as the latest complete checkpoint.
    """

    slot: int
    latest: int
    groups: dict
    dataset_attrs: dict = field(repr=False)

    @property
    def run(self):
        return self.groups["run"]

    @property
    def system(self):
        return self.groups["system"]

    @property
    def integrator(self):
        return self.groups["integrator"]

    @property
    def time(self):
        """Simulated time of the checkpoint (s)."""
        return self.groups["run"]["time"]


def read_group(group, where):
    """A checkpoint group as one dict of attributes and datasets (names must not clash)."""
    values = attributes(group)
    datasets, dataset_attrs = read_datasets(group)
    clash = sorted(set(values) & set(datasets))
    if clash:
        raise ValueError(f"{where} has attributes and datasets of the same name: {clash}")
    values.update(datasets)
    return values, dataset_attrs


def read_checkpoint(slot_group, slot, latest, where):
    groups, dataset_attrs = {}, {}
    for name, group in slot_group.items():
        if not isinstance(group, h5py.Group):
            raise ValueError(f"{where}/{name} is not a group")
        groups[name], dataset_attrs[name] = read_group(group, f"{where}/{name}")
    return Checkpoint(slot=slot, latest=latest, groups=groups, dataset_attrs=dataset_attrs)
