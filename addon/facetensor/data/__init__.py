"""Data sets and face models for facetensor (plain Python, no bpy).

- ``facs``: the BU-3DFE expression codes, FACS action-unit prototypes of the
  six emotions, and the AU -> ICT shape table;
- ``ict``: the ICT Face Model Light loader (``load_ict``, ``ICTModel``);
- ``face_set``: faces in correspondence with their labels (``FaceSet``) and
  the reader of written sets (``read_face_set``).

The simulated BU-3DFE twin is not here: it is in the lab
(lab/ in a checkout), which is not shipped with the add-on.

Submodules are imported on first use, so importing this package needs
neither the data nor the native core (reading meshes does).
"""
from __future__ import annotations

import importlib

_LAZY = {
    "EXPRESSIONS": "facs", "EMOTIONS": "facs", "EMOTION_PROTOTYPES": "facs",
    "ACTION_UNITS": "facs",
    "ICTModel": "ict", "load_ict": "ict", "find_ict": "ict",
    "FACE_AREA": "ict", "NARROW_FACE": "ict",
    "FaceSet": "face_set", "read_face_set": "face_set",
}

__all__ = sorted(_LAZY) + ["face_set", "facs", "ict"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    if name in ("face_set", "facs", "ict"):
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
