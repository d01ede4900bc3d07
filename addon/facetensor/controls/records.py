"""The record of facetensor's controls on an object: machine-readable, no Python needed.

One custom property, ``_facetensor_controls`` (the leading _ keeps it apart from
the controls' own ``facetensor_<name>`` properties), holds a dictionary (a
Blender ID property group, saved with the file, readable without the add-on as
``obj["_facetensor_controls"].to_dict()``)::

    {"format": "facetensor-controls", "format_version": 1,
     "controls": {"facetensor_happiness": {
         "family": "expression", "shape_key": "ft_happiness", "range": [-0.61, 1.72],
         "source": {"type": "model", "kind": "two_class_direction", "file": "happiness.npz",
                    "sha256": "9f2c...", "learnt_from": "simulated set"}}}}

A landmark transfer's source is ``{"type": "landmark_transfer", "neutral": {...},
"expression": {...}, "landmarks": "43", "n_landmarks": 43, "align": "similarity",
"anchors": ""}``, each shape ``{"object": name, "file": base name, "sha256": hex}``
(empty strings for what does not apply). docs/blender-controls.md describes it.

This module turns records into plain dictionaries and back; ``blender/controls.py``
stores them. Reading is lenient (an entry that does not parse is treated as
missing, so a hand-edited record never breaks a panel); writing refuses a record
a newer facetensor wrote.
"""
from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import FileError, InputError, MissingFileError
from .families import check_family

RECORD_PROPERTY = "_facetensor_controls"
FORMAT = "facetensor-controls"
FORMAT_VERSION = 1


def sha256_of_file(path: str | os.PathLike) -> str:
    """Hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                digest.update(chunk)
    except FileNotFoundError:
        raise MissingFileError(f"{os.fspath(path)}: no such file", path) from None
    except OSError as e:
        raise FileError(f"{os.fspath(path)}: cannot be read ({e.strerror or e})", path) from None
    return digest.hexdigest()


def _text(d: Mapping, key: str) -> str:
    value = d.get(key, "")
    if not isinstance(value, str):
        raise InputError(f"record field {key!r} should be text, got {value!r}")
    return value


@dataclass(frozen=True)
class ModelSource:
    """The model a control came from: its file kind, file name and content hash
    (both empty when the model was not read from a file), and the data it was learnt from."""
    kind: str
    file: str = ""
    sha256: str = ""
    learnt_from: str = ""

    @classmethod
    def of_file(cls, path, kind: str, learnt_from: str = "") -> ModelSource:
        return cls(kind, os.path.basename(os.fspath(path)), sha256_of_file(path), learnt_from)

    def to_dict(self) -> dict:
        return {"type": "model", "kind": self.kind, "file": self.file, "sha256": self.sha256,
                "learnt_from": self.learnt_from}

    @classmethod
    def from_dict(cls, d: Mapping) -> ModelSource:
        return cls(_text(d, "kind"), _text(d, "file"), _text(d, "sha256"), _text(d, "learnt_from"))


@dataclass(frozen=True)
class SourceShape:
    """One source face of a landmark transfer: a Blender object, a mesh file, or (all empty) an array."""
    object: str = ""
    file: str = ""
    sha256: str = ""

    @classmethod
    def of_file(cls, path) -> SourceShape:
        return cls(file=os.path.basename(os.fspath(path)), sha256=sha256_of_file(path))

    @property
    def label(self) -> str:
        return self.object or self.file or "arrays"

    def to_dict(self) -> dict:
        return {"object": self.object, "file": self.file, "sha256": self.sha256}

    @classmethod
    def from_dict(cls, d: Mapping) -> SourceShape:
        return cls(_text(d, "object"), _text(d, "file"), _text(d, "sha256"))


@dataclass(frozen=True)
class TransferSource:
    """What a landmark transfer was made from: the two source faces and the landmarks used."""
    neutral: SourceShape
    expression: SourceShape
    landmarks: str          # the set asked for ("33", "43"); the face's vertex group of that name wins
    n_landmarks: int
    align: str = "similarity"
    anchors: str = ""       # "rim", "" for none, or "<k> vertices"

    def to_dict(self) -> dict:
        return {"type": "landmark_transfer", "neutral": self.neutral.to_dict(),
                "expression": self.expression.to_dict(), "landmarks": self.landmarks,
                "n_landmarks": int(self.n_landmarks), "align": self.align, "anchors": self.anchors}

    @classmethod
    def from_dict(cls, d: Mapping) -> TransferSource:
        n = d.get("n_landmarks")
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool):
            raise InputError(f"record field 'n_landmarks' should be a count, got {n!r}")
        return cls(SourceShape.from_dict(_mapping(d, "neutral")), SourceShape.from_dict(_mapping(d, "expression")),
                   _text(d, "landmarks"), int(n), _text(d, "align"), _text(d, "anchors"))


Source = ModelSource | TransferSource
_SOURCE_TYPES = {"model": ModelSource, "landmark_transfer": TransferSource}


def _mapping(d: Mapping, key: str) -> Mapping:
    value = d.get(key)
    if not isinstance(value, Mapping):
        raise InputError(f"record field {key!r} should be a dictionary, got {value!r}")
    return value


def source_from_dict(d: Mapping) -> Source:
    """A control's source record (model or transfer) from its stored dict."""
    kind = d.get("type") if isinstance(d, Mapping) else None
    if kind not in _SOURCE_TYPES:
        raise InputError(f"a control's source has an unknown type {kind!r} (known: {', '.join(_SOURCE_TYPES)})")
    return _SOURCE_TYPES[kind].from_dict(d)


@dataclass(frozen=True)
class ControlRecord:
    """What the object keeps about one control, keyed by its property name."""
    family: str
    shape_key: str
    range: tuple[float, float]
    source: Source

    def to_dict(self) -> dict:
        return {"family": self.family, "shape_key": self.shape_key,
                "range": [float(self.range[0]), float(self.range[1])], "source": self.source.to_dict()}

    @classmethod
    def from_dict(cls, d: Mapping) -> ControlRecord:
        if not isinstance(d, Mapping):
            raise InputError(f"a control's record should be a dictionary, got {d!r}")
        family = _text(d, "family")
        check_family(family)
        r = d.get("range")
        try:
            lo, hi = (float(v) for v in r)
        except (TypeError, ValueError):
            raise InputError(f"record field 'range' should be two numbers, got {r!r}") from None
        return cls(family, _text(d, "shape_key"), (lo, hi), source_from_dict(_mapping(d, "source")))


def is_ours(value) -> bool:
    """Whether a stored record property was written by facetensor (any format version)."""
    return isinstance(value, Mapping) and value.get("format") == FORMAT and isinstance(value.get("controls"), Mapping)


def read_records(value: Mapping | None) -> dict[str, ControlRecord]:
    """The records in a stored record property (``None`` if the object has none), by property name.
    Entries that do not parse are left out, as is everything of an unknown format."""
    if not is_ours(value):
        return {}
    controls = value["controls"]
    out = {}
    for prop, entry in controls.items():
        try:
            out[str(prop)] = ControlRecord.from_dict(entry)
        except ValueError:
            continue
    return out


def check_writable(value, where: str = "the object") -> None:
    """Raise unless facetensor may add entries to the stored record ``value`` (None: there is none)."""
    if value is None:
        return
    if not is_ours(value):
        raise InputError(f"{where} has a property {RECORD_PROPERTY!r} that facetensor did not make; "
                         "rename or remove it first")
    version = value.get("format_version")
    if not isinstance(version, (int, np.integer)) or version > FORMAT_VERSION:
        raise InputError(f"{where}'s control record has format version {version!r}; this facetensor "
                         f"writes version {FORMAT_VERSION}: update the add-on")


def empty_record() -> dict:
    """The object's control record with no control in it yet."""
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "controls": {}}
