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

from ..controls.carry import RestShape
from ..controls.records import SourceShape, TransferSource
from ..controls.specs import landmark_transfer_spec
from ..data.ict import TOPOLOGY_SIZES
from ..data.landmark_sets import LANDMARK_SETS, landmark_indices
from ..errors import InputError
from ..io.mesh import read_mesh
from ..synthesise.landmark_transfer import LandmarkTransfer
from . import binding
from .controls import ExpressionControl, add_controls
from .objects import base_coordinates, check_mesh
from .placement import check_ict_topology, placed, through_binding

GROUP_PREFIX = "ft_landmarks_"


def group_name(landmarks: str) -> str:
    return GROUP_PREFIX + landmarks


def add_landmark_groups(obj, sets=("33", "43")) -> list[str]:
    """Vertex groups ``ft_landmarks_<set>`` on ``obj`` (ICT topology, or a head bound to it:
    then the vertices that follow the landmark vertices most), one per set.

    A group that already exists is left as it is: it may hold the artist's edits.
    """
    check_mesh(obj, "landmark groups")
    n = len(obj.data.vertices)
    bound = through_binding(obj, TOPOLOGY_SIZES)
    if not bound:
        check_ict_topology(obj, "the landmark sets")
    indices = {}
    for name in sets:
        idx = landmark_indices(name)
        if bound:
            idx = binding.landmark_vertices(obj, idx).tolist()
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
    check_mesh(target, "landmark transfer")
    if through_binding(target, TOPOLOGY_SIZES):
        return _add_bound_landmark_transfer(target, source_neutral, source_expression, name, landmarks, align,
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


def _add_bound_landmark_transfer(obj, source_neutral, source_expression, name: str, landmarks: str, align: str,
                                 max_intensity: float, replace: bool) -> ExpressionControl:
    """Landmark transfer onto a bound head: the field is made on the ICT template (its neutral,
    cm) from sources on the ICT topology (objects, files or arrays), then carried through the
    binding."""
    template = binding.template_of(obj)
    base = template.mesh.vertices.astype(np.float64)
    indices = np.array(landmark_indices(landmarks), np.int64)
    transfer = LandmarkTransfer(base, indices)

    def on_template(source):  # an ICT-topology object (face area or full head) as its rest positions
        if getattr(source, "type", None) == "MESH" and len(source.data.vertices) in TOPOLOGY_SIZES:
            return base_coordinates(source).astype(np.float64)
        if getattr(source, "type", None) == "MESH":
            raise InputError(f"source {source.name!r} has {len(source.data.vertices)} vertices, not the ICT "
                             "topology: a landmark transfer onto a bound head takes sources on the template")
        return source

    sn = _source_landmarks(on_template(source_neutral), indices, None, landmarks)
    se = _source_landmarks(on_template(source_expression), indices, None, landmarks)
    field = transfer.field(sn, se, align)
    source = TransferSource(_source_shape(source_neutral), _source_shape(source_expression), str(landmarks),
                            int(indices.size), align, "")
    spec = landmark_transfer_spec(name, field, max_intensity, source)
    (control,) = add_controls(obj, placed(obj, [spec], RestShape(base, "the template")), replace)
    return control
