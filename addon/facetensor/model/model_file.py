"""The model file: a numpy ``.npz`` without pickled objects, versioned.

Every file carries ``format`` ("facetensor-model"), ``format_version`` and
``kind``; the fields of each kind are documented in docs/model-format.md.
Loading checks all of them and names the file and the field at fault; the
file's members are checked before they are read (``io.npz.read_npz``), and it
is written atomically (``io.npz.write_npz``).
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import InputError
from ..io.npz import read_npz, write_npz

FORMAT = "facetensor-model"
FORMAT_VERSION = 1


def save(path: str | os.PathLike, kind: str, fields: dict[str, np.ndarray]) -> None:
    """Write ``fields`` as a model file of ``kind`` (a compressed, versioned .npz with the format header)."""
    path = os.fspath(path)
    if not path.endswith(".npz"):
        raise InputError(f"{path}: model files end in .npz", path)
    header = {"format": np.array(FORMAT), "format_version": np.array(FORMAT_VERSION), "kind": np.array(kind)}
    write_npz(path, {**header, **fields}, compressed=True)


class ModelFields:
    """A model file's arrays, read by name with their dtype and shape checked (InputError naming the file)."""
    def __init__(self, path: str, data: dict[str, np.ndarray]):
        self.path, self.data = path, data

    def array(self, name: str, dtype, shape=None, ndim=None) -> np.ndarray:
        if name not in self.data:
            raise InputError(f"{self.path}: field {name!r} is missing", self.path)
        a = self.data[name]
        if dtype is str:
            if a.dtype.kind != "U":
                raise InputError(f"{self.path}: field {name!r} should be text, is {a.dtype}", self.path)
        else:
            if a.dtype.kind not in "fiub":
                raise InputError(f"{self.path}: field {name!r} should be numeric, is {a.dtype}", self.path)
            a = a.astype(dtype)
            if a.dtype.kind == "f" and not np.isfinite(a).all():
                raise InputError(f"{self.path}: field {name!r} has NaN or infinite values", self.path)
        if shape is not None and a.shape != tuple(shape):
            raise InputError(f"{self.path}: field {name!r} has shape {a.shape}, expected {tuple(shape)}",
                             self.path)
        if ndim is not None and a.ndim != ndim:
            raise InputError(f"{self.path}: field {name!r} should have {ndim} dimensions, has {a.ndim}", self.path)
        return a


def _arrays(path: str, keys=None) -> dict:
    """The file's arrays (only ``keys`` when given; the other members are not read)."""
    return read_npz(path, keys, what="model")


def _header(path: str, data: dict) -> str:
    """Check format and version; return the kind."""
    f = ModelFields(path, data)
    if "format" not in data or str(data["format"]) != FORMAT:
        raise InputError(f"{path}: not a facetensor model file (no format={FORMAT!r} field)", path)
    version = int(f.array("format_version", np.int64, shape=()))
    if version > FORMAT_VERSION:
        raise InputError(f"{path}: model format version {version} is newer than this facetensor "
                         f"reads ({FORMAT_VERSION}); update the add-on", path)
    return str(f.array("kind", str, shape=()))


def peek_kind(path: str | os.PathLike) -> str:
    """The ``kind`` of a model file, reading only its header."""
    path = os.fspath(path)
    return _header(path, _arrays(path, ("format", "format_version", "kind")))


def load(path: str | os.PathLike, kind: str) -> ModelFields:
    """The fields of the model file at ``path``, checked to be a facetensor model of ``kind`` (InputError naming it)."""
    path = os.fspath(path)
    data = _arrays(path)
    found = _header(path, data)
    if found != kind:
        raise InputError(f"{path}: holds a {found!r} model, expected {kind!r}", path)
    return ModelFields(path, data)
