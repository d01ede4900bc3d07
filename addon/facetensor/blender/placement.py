"""Where a model's displacements go on an object: the one place that tells a head on the
model's own topology from a head bound to the template (``blender/binding.py``).

A head is driven **through its binding** when it is bound and its vertex count is not one of
the model's topology; otherwise its vertices must be the model's own, in the model's vertex
order, in any rotation, scale and position (``controls.specs.check_correspondence``).
"""
from __future__ import annotations

from collections.abc import Sequence

from ..controls.carry import carried_specs, check_carried
from ..controls.specs import ControlSpec, in_frame
from ..controls.specs import check_correspondence as _check_rest_shape
from ..data.ict import TOPOLOGY_SIZES
from ..errors import InputError
from . import binding
from .objects import base_coordinates, check_mesh


def through_binding(obj, sizes: Sequence[int]) -> bool:
    """Whether displacements made for a topology of ``sizes`` vertices reach ``obj`` through its
    binding: it is bound, and not itself of one of those sizes."""
    return binding.is_bound(obj) and len(obj.data.vertices) not in sizes


def check_correspondence(obj, model, min_similarity: float = 0.9):
    """Raise unless ``obj``'s rest shape can be in vertex correspondence with the model, in any
    rotation, scale or position (its rotation or scale applied, or imported with other axes);
    returns the 3 x 3 map from the model's displacements to the object's local frame and units.

    ``model`` is any model with ``vertex_count``, ``mean`` and ``source``
    (two-class, tensor, ASM, ``controls.carry.RestShape``).
    """
    check_mesh(obj, "controls")
    return _check_rest_shape(base_coordinates(obj), model, f"object {obj.name!r}", min_similarity, path=obj.name)


def placed(obj, specs: Sequence[ControlSpec], model) -> list[ControlSpec]:
    """``specs``, made on ``model``'s topology (its ``vertex_count``, ``mean``, ``source``; cm),
    as displacements of ``obj``'s own vertices in its local frame and units: through its binding
    (``through_binding``), else checked against the model's rest shape."""
    if through_binding(obj, (int(model.vertex_count),)):
        check_carried(model)
        return carried_specs(specs, binding.read_binding(obj))
    return in_frame(specs, check_correspondence(obj, model))


def check_ict_topology(obj, what: str) -> None:
    """Refuse a head of another topology that is not bound: ICT vertex indices would land anywhere."""
    n = len(obj.data.vertices)
    if n not in TOPOLOGY_SIZES:
        raise InputError(f"object {obj.name!r} has {n} vertices, not the ICT template's topology "
                         f"({', '.join(f'{c:,}' for c in TOPOLOGY_SIZES)}): {what} would use the template's "
                         "vertex numbers in the wrong places. Bind the head first (facetensor > Own Head > "
                         "Bind Head)", path=obj.name)
