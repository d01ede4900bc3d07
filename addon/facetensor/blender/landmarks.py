"""Landmarks in Blender: the 33/43 sets as vertex groups an artist can see and
edit, and landmark expression transfer as a control.

A set lives on a face as the vertex group ``ft_landmarks_<set>`` (weight 1 on
each landmark vertex). Transfer reads the landmarks from that group when the
target has it, so adding, removing or moving (reassigning) vertices in the
group changes the result; without it, the named set's ICT vertices are used.
"""
from __future__ import annotations

import os

import numpy as np

from ..controls.records import SourceShape, TransferSource
from ..controls.specs import landmark_transfer_spec
from ..data.landmark_sets import LANDMARK_SETS, landmark_indices
from ..errors import InputError
from ..io.mesh import read_mesh
from ..synthesise.landmark_transfer import LandmarkTransfer
from .controls import ExpressionControl, add_controls
from .objects import base_coordinates

GROUP_PREFIX = "ft_landmarks_"


def group_name(landmarks: str) -> str:
    return GROUP_PREFIX + landmarks


def check_ict_topology(obj, what: str) -> None:
    """Refuse a head of another topology that is not bound: ICT vertex indices would land anywhere."""
    from .binding import ICT_COUNTS
    n = len(obj.data.vertices)
    if n not in ICT_COUNTS:
        raise InputError(f"object {obj.name!r} has {n} vertices, not the ICT template's topology "
                         f"({', '.join(f'{c:,}' for c in ICT_COUNTS)}): {what} would use the template's vertex "
                         "numbers in the wrong places. Bind the head first (facetensor > Own Head > Bind Head)",
                         path=obj.name)


def add_landmark_groups(obj, sets=("33", "43")) -> list[str]:
    """Vertex groups ``ft_landmarks_<set>`` on ``obj`` (ICT topology, or a head bound to it:
    then the vertices that follow the landmark vertices most), one per set.

    A group that already exists is left as it is: it may hold the artist's edits.
    """
    from .binding import is_bound, landmark_vertices
    if obj is None or obj.type != "MESH":
        raise InputError(f"landmark groups need a mesh object, got {getattr(obj, 'type', None)!r}")
    n = len(obj.data.vertices)
    bound = is_bound(obj)
    if not bound:
        check_ict_topology(obj, "the landmark sets")
    indices = {}
    for name in sets:
        idx = landmark_indices(name)
        if bound:
            idx = landmark_vertices(obj, idx).tolist()
        elif max(idx) >= n:
            raise InputError(f"object {obj.name!r} has {n} vertices, too few for the ICT landmark set "
                             f"{name!r} (needs vertex {max(idx)})")
        indices[name] = idx
    made = []
    for name in sets:
        if group_name(name) in obj.vertex_groups:
            continue
        group = obj.vertex_groups.new(name=group_name(name))
        group.add(indices[name], 1.0, "REPLACE")
        made.append(group.name)
    return made


def group_indices(obj, name: str) -> np.ndarray:
    """Sorted vertex indices in vertex group ``name`` with weight > 0."""
    group = obj.vertex_groups.get(name)
    if group is None:
        raise InputError(f"object {obj.name!r} has no vertex group {name!r}")
    gi = group.index
    return np.array(sorted(v.index for v in obj.data.vertices
                           if any(g.group == gi and g.weight > 0 for g in v.groups)), np.int64)


def landmarks_of(obj, landmarks: str) -> np.ndarray:
    """The landmark vertices to use on ``obj``: its (possibly edited) group, else the named set."""
    if group_name(landmarks) in obj.vertex_groups:
        return group_indices(obj, group_name(landmarks))
    if landmarks in LANDMARK_SETS:
        return np.array(landmark_indices(landmarks), np.int64)
    raise InputError(f"object {obj.name!r} has no vertex group {group_name(landmarks)!r} and "
                     f"{landmarks!r} is not a known set ({', '.join(LANDMARK_SETS)})")


def _source_landmarks(source, indices: np.ndarray, target, landmarks: str) -> np.ndarray:
    """The source's landmark positions: the target's vertices if the topologies match,
    else the source's own group of the same name (same count, paired in vertex order)."""
    if isinstance(source, (str, os.PathLike)):
        source = read_mesh(source).vertices
    if isinstance(source, np.ndarray):
        return source[indices] if source.shape[0] != indices.size else source
    co = base_coordinates(source)
    if len(co) == len(target.data.vertices):
        return co[indices]
    own = group_indices(source, group_name(landmarks)) if group_name(landmarks) in source.vertex_groups else None
    if own is None or own.size != indices.size:
        raise InputError(f"source {source.name!r} has another topology than the target and no vertex group "
                         f"{group_name(landmarks)!r} with {indices.size} landmarks")
    return co[own]


def _source_shape(source) -> SourceShape:
    """The record of a source face: its file (name and sha256), its object, or an array."""
    if isinstance(source, (str, os.PathLike)):
        return SourceShape.of_file(source)
    if isinstance(source, np.ndarray):
        return SourceShape()
    return SourceShape(object=source.name)


def _anchors_text(anchors) -> str:
    if anchors is None:
        return ""
    if isinstance(anchors, str):
        return anchors
    return f"{len(anchors)} vertices"


def add_landmark_transfer_control(target, source_neutral, source_expression, name: str = "transfer",
                                  landmarks: str = "43", anchors=None, align: str = "similarity",
                                  max_intensity: float = 2.0, replace: bool = False) -> ExpressionControl:
    """Transfer a source's neutral -> expression change onto ``target`` through landmarks.

    Sources are mesh objects, mesh files (paths) or (n, 3) arrays; the control
    ``facetensor_<name>`` runs from 0 (the target as it is) through 1 (the source's
    expression) to ``max_intensity`` (a caricature). The field is fixed when the control
    is made: after editing the landmarks, run this again to update it. The record names
    the source objects, or the files and their sha256.
    """
    if target is None or target.type != "MESH":
        raise InputError(f"landmark transfer needs a mesh target, got {getattr(target, 'type', None)!r}")
    from .binding import ICT_COUNTS, add_bound_landmark_transfer, is_bound
    if is_bound(target) and len(target.data.vertices) not in ICT_COUNTS:
        return add_bound_landmark_transfer(target, source_neutral, source_expression, name, landmarks, align,
                                           max_intensity, replace)
    if group_name(landmarks) not in target.vertex_groups:
        check_ict_topology(target, "landmark transfer")
    if not 1 <= max_intensity <= 10:
        raise InputError(f"max_intensity must be between 1 and 10, got {max_intensity}")
    indices = landmarks_of(target, landmarks)
    base = base_coordinates(target).astype(np.float64)
    transfer = LandmarkTransfer(base, indices, anchors=anchors)
    sn = _source_landmarks(source_neutral, indices, target, landmarks)
    se = _source_landmarks(source_expression, indices, target, landmarks)
    field = transfer.field(sn, se, align)
    source = TransferSource(_source_shape(source_neutral), _source_shape(source_expression), str(landmarks),
                            int(indices.size), align, _anchors_text(anchors))
    (control,) = add_controls(target, [landmark_transfer_spec(name, field, max_intensity, source)], replace)
    return control
