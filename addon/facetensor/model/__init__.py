"""Statistical models of faces in correspondence, and their files.

- ``two_class``: PCA + mLDA direction between two classes (``TwoClassModel``);
- ``discriminant``: multi-class PCA + mLDA (``DiscriminantModel``);
- ``asm``: the active shape model (``ShapeModel``);
- ``tensor``: HOSVD, pairwise directions, personalised synthesis (``TensorModel``);
- ``model_file``: the versioned .npz format they share.

A model class that has a file carries its file's ``kind`` and a ``load(path)``; ``load_model``
reads any of them. The three above are known here; another family is added with
``controls.model_kinds.register_kind``, which also makes its files loadable.
"""
from __future__ import annotations

from ..errors import InputError
from . import asm, model_file, tensor, two_class

_LOADABLE: dict[str, type] = {cls.kind: cls for cls in (two_class.TwoClassModel, tensor.TensorModel,
                                                          asm.ShapeModel)}


def register_model_class(cls: type) -> None:
    """Make files of ``cls.kind`` loadable by ``load_model`` (through ``cls.load``)."""
    _LOADABLE[cls.kind] = cls


def load_model(path):
    """Load any facetensor model file, whatever its kind."""
    kind = model_file.peek_kind(path)
    if kind not in _LOADABLE:
        raise InputError(f"{path}: unknown model kind {kind!r} (known: {', '.join(_LOADABLE)})", path)
    return _LOADABLE[kind].load(path)
