"""HDF5 attributes and datasets as plain Python values and numpy arrays."""
import h5py
import numpy as np


def attribute_value(value):
    """An attribute as h5py returns it, as a Python value.

    Numpy scalars become int / float / bool (exactly: a uint64 becomes an int, a double a
    float), fixed-length strings (bytes) become str, arrays stay numpy arrays.
    """
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


def attributes(obj):
    """Every attribute of an HDF5 object, in file order, as Python values."""
    return {name: attribute_value(value) for name, value in obj.attrs.items()}


def dataset_value(dataset):
    """A whole dataset as a numpy array of its stored type (strings as str)."""
    if h5py.check_string_dtype(dataset.dtype) is not None:
        return dataset.asstr()[()]
    return dataset[()]


def read_datasets(group):
    """Every dataset under a group, recursively, keyed by its path relative to the group.

    Returns (values, attrs): values[name] is the numpy array, attrs[name] the dataset's
    own attributes (units, description, ...) as Python values.
    """
    values, attrs = {}, {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            values[name] = dataset_value(obj)
            attrs[name] = attributes(obj)

    group.visititems(visit)
    return values, attrs
