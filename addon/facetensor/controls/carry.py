"""Specs made on the ICT template carried onto a head of another topology through its binding.

A model's displacements are per template vertex (cm, ICT topology: the face area's 9,409
vertices or more); ``synthesise.binding.HeadBinding`` maps them onto the head's own vertices,
in its local frame and units. Which heads go this way is decided in one place,
``blender.placement``.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..data.ict import FACE_AREA, N_VERTICES, TOPOLOGY_SIZES
from ..errors import InputError
from .specs import ControlSpec


def check_carried(model) -> None:
    """Refuse, with what to do, a model whose vertex count cannot be the bound template's."""
    n = int(model.vertex_count)
    if n < FACE_AREA and n not in TOPOLOGY_SIZES:
        raise InputError(f"the model ({model.source or 'file'}) has {n} vertices: not the ICT face area "
                         f"({FACE_AREA:,}) or full head ({N_VERTICES:,}), so it cannot be carried through a binding")


def carried_specs(specs: Sequence[ControlSpec], binding) -> list[ControlSpec]:
    """``specs`` (template displacements) re-made for the bound head: each displacement carried
    through ``binding`` into the head's local frame and units, in one product for the batch."""
    if not specs:
        return []
    n = min(min(len(s.delta) for s in specs), binding.n_template)
    D = np.stack([np.asarray(s.delta, np.float32)[:n] for s in specs])
    moved = binding.transfer(D)
    return [replace(s, delta=np.ascontiguousarray(moved[i])) for i, s in enumerate(specs)]


def first_vertices(specs: Sequence[ControlSpec], n: int) -> list[ControlSpec]:
    """``specs`` on a prefix of their topology (the ICT face area of a full-head model)."""
    return [replace(s, delta=np.ascontiguousarray(s.delta[:n], np.float32)) for s in specs]


@dataclass(frozen=True)
class RestShape:
    """A topology's rest shape as ``check_correspondence`` and ``blender.placement`` take a model:
    its ``mean`` ((n, 3), cm) and where it comes from."""
    mean: np.ndarray
    source: str

    @property
    def vertex_count(self) -> int:
        return len(self.mean)
