"""A user's own head in Blender: bound once to the ICT template, then every control family on it.

``bind_object(obj)`` registers the ICT template onto the object's mesh in world space (its rest
shape: the reference shape key or the vertices; modifiers, armature, UVs and vertex groups are
left as they are) and stores on the object, so that it is saved with the .blend:

- point attributes ``ft_bind_corner_0..2`` (INT: the template vertices of each vertex's
  triangle), ``ft_bind_barycentric`` (FLOAT_VECTOR), ``ft_bind_weight`` (FLOAT, 0 for parts that
  stay still), ``ft_bind_offset`` (FLOAT, signed distance to the fitted surface along the bound
  triangle's normal, in object units: the units of the vertex positions it sits beside, so
  that it scales with the object as they do; record version 1 stored world units) and
  ``ft_bind_region`` (INT, the seam label: lips and eyelids, ``synthesise.binding``);
- the record ``_facetensor_binding`` (format, version, template, the template -> world map of
  displacements, the object's ``matrix_world`` and a sample of its local vertices at binding
  time, and a short report).

Binding again writes the new attributes under staged names and swaps them in only when all are
written, so a failed re-bind leaves the earlier binding as it was.

A model's per-template-vertex displacement (cm) then becomes the object's own: carried through
the binding, turned from the template frame into world space by the registration's pose and the
world's units, and into the object's local frame by the inverse of its transform. If the
transform was applied since binding (the local vertices changed, the world ones did not), the
current transform is used; if the mesh itself changed, the binding is refused ("bind it again").

Which heads take a model through their binding is decided in ``blender/placement.py``; the
controls are then written as on the ICT head (``blender/controls.py``): the same shape keys,
bounded properties, Python-free drivers and records. Nothing of the user's is changed.
"""
from __future__ import annotations

import json

import numpy as np

from ..errors import InputError
from ..io.mesh import Mesh
from ..synthesise import binding as _binding
from .objects import base_coordinates, check_mesh
from .registration import read_scan_landmarks

RECORD = "_facetensor_binding"
FORMAT = "facetensor-head-binding"
VERSION = 2  # 2: ft_bind_offset in object units (1: world units)
CORNERS = ("ft_bind_corner_0", "ft_bind_corner_1", "ft_bind_corner_2")
BARYCENTRIC, WEIGHT, OFFSET, REGION = "ft_bind_barycentric", "ft_bind_weight", "ft_bind_offset", "ft_bind_region"
ATTRIBUTES = CORNERS + (BARYCENTRIC, WEIGHT, OFFSET, REGION)
SAMPLE = 16  # vertices whose local position at binding time tells if the mesh or its transform changed


class BindingTemplates:
    """The registration templates of bound heads, by region ("face", "head"), loaded once."""

    def __init__(self):
        self._by_region = {}

    def get(self, region: str):
        if region not in self._by_region:
            self._by_region[region] = _binding.head_template(region)
        return self._by_region[region]

    def put(self, region: str, template) -> None:
        self._by_region[region] = template

    def clear(self) -> None:
        self._by_region.clear()


templates = BindingTemplates()


def _matrix(obj) -> np.ndarray:
    return np.array(obj.matrix_world, np.float64).reshape(4, 4)


def world_mesh(obj) -> Mesh:
    """The object's rest shape (reference key or vertices) in world space, with its faces."""
    check_mesh(obj, "binding a head")
    me = obj.data
    nv, nf = len(me.vertices), len(me.polygons)
    if nv == 0 or nf == 0:
        raise InputError(f"object {obj.name!r} has {nv} vertices and {nf} faces; a head to bind needs faces",
                         path=obj.name)
    local = base_coordinates(obj).astype(np.float64)
    M = _matrix(obj)
    world = local @ M[:3, :3].T + M[:3, 3]
    idx = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", idx)
    start = np.empty(nf, np.int32)
    me.polygons.foreach_get("loop_start", start)
    total = np.empty(nf, np.int32)
    me.polygons.foreach_get("loop_total", total)
    order = np.argsort(start, kind="stable")
    start, total = start[order], total[order]
    offsets = np.zeros(nf + 1, np.int32)
    np.cumsum(total, out=offsets[1:])
    corners = idx if np.array_equal(start, offsets[:-1]) else \
        np.concatenate([idx[s:s + t] for s, t in zip(start, total, strict=True)])
    return Mesh(world, np.ascontiguousarray(corners, np.int32), offsets, source=obj.name)


def _sample_indices(n: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(SAMPLE, n)).astype(np.int64))


def is_bound(obj) -> bool:
    return obj is not None and getattr(obj, "type", None) == "MESH" and RECORD in obj.keys()


def _stored(obj) -> dict:
    value = obj[RECORD]
    return value.to_dict() if hasattr(value, "to_dict") else dict(value)


def binding_report(obj) -> dict:
    """The short report stored with the binding (empty if the object is not bound)."""
    if not is_bound(obj):
        return {}
    try:
        return json.loads(_stored(obj).get("report", "{}"))
    except (TypeError, ValueError):
        return {}


def _remove_attribute(me, name: str) -> None:
    attr = me.attributes.get(name)
    if attr is not None:
        me.attributes.remove(attr)


def _uniform_scale(M: np.ndarray) -> float:
    """The mean linear scale of a transform (cube root of its 3x3 determinant)."""
    return float(abs(np.linalg.det(M[:3, :3]))) ** (1.0 / 3.0)


def object_offset(world_offset: np.ndarray, world_normals: np.ndarray | None, M: np.ndarray) -> np.ndarray:
    """Signed distances to the fitted surface in object units, from world units: a world distance
    d along the bound triangle's unit normal n is d / |A^T n| in the object's frame (A: the 3x3 of
    ``matrix_world``), exact for any scale, uniform or not. Without normals (or for a degenerate
    triangle) the transform's mean scale is used, exact for a uniform scale."""
    A = M[:3, :3]
    scale = np.full(len(world_offset), _uniform_scale(A))
    if world_normals is not None:
        n = np.asarray(world_normals, np.float64)
        length = np.linalg.norm(n, axis=1)
        ok = length > 0
        scale[ok] = np.linalg.norm((n[ok] / length[ok, None]) @ A, axis=1)
    return np.asarray(world_offset, np.float64) / scale


def _bound_triangle_normals(head: _binding.HeadBinding) -> np.ndarray | None:
    """(q, 3) world normals (not unit) of each vertex's bound triangle on the fitted template, or None
    when the fitted vertices are not at hand."""
    if head.fitted is None:
        return None
    F = np.asarray(head.fitted, np.float64)[head.corners]
    return np.cross(F[:, 1] - F[:, 0], F[:, 2] - F[:, 0])


def _binding_columns(head: _binding.HeadBinding, offset: np.ndarray) -> list[tuple[str, str, str, np.ndarray]]:
    """(attribute, type, foreach field, values) of every point attribute of a binding."""
    columns = [(name, "INT", "value", np.ascontiguousarray(head.corners[:, k], np.int32))
               for k, name in enumerate(CORNERS)]
    return columns + [(BARYCENTRIC, "FLOAT_VECTOR", "vector", head.barycentric.astype(np.float32).ravel()),
                      (WEIGHT, "FLOAT", "value", head.weight.astype(np.float32)),
                      (OFFSET, "FLOAT", "value", offset.astype(np.float32)),
                      (REGION, "INT", "value", np.ascontiguousarray(head.region, np.int32))]


def _check_new_binding(obj, head: _binding.HeadBinding, offset: np.ndarray) -> None:
    """Refuse, before anything is written, a binding that is not whole and finite for this mesh."""
    n = len(obj.data.vertices)
    if head.n_vertices != n:
        raise InputError(f"object {obj.name!r}: the binding has {head.n_vertices} vertices, the mesh {n}; "
                         "nothing was changed", path=obj.name)
    if not (np.isfinite(offset).all() and np.isfinite(head.barycentric).all() and np.isfinite(head.weight).all()
            and np.isfinite(head.to_mesh).all()):
        raise InputError(f"object {obj.name!r}: the registration gave NaN or infinite values; nothing was "
                         "changed (try landmarks, or the other template)", path=obj.name)


STAGED = "ft_staged_"  # new binding attributes are written under this prefix, then renamed
KEPT = "ft_kept_"      # the earlier binding's attributes while the new ones take their names


def _write_point_attribute(me, name: str, kind: str, field: str, values: np.ndarray) -> None:
    _remove_attribute(me, name)
    me.attributes.new(name, kind, "POINT").data.foreach_set(field, values)


def _rename_attribute(me, name: str, new_name: str) -> None:
    me.attributes[name].name = new_name  # looked up by name each time: a removal may move the others


def _write_binding(obj, columns, record: dict) -> None:
    """Write a binding so that a failure at any point leaves the earlier one (attributes and
    record) exactly as it was: the new attributes are written under staged names first, then the
    record, then the names are swapped; a failure part way through the swap undoes it."""
    me = obj.data
    earlier = _stored(obj) if RECORD in obj.keys() else None
    for name in ATTRIBUTES:  # left over by an interrupted session, never the earlier binding's
        _remove_attribute(me, STAGED + name)
        _remove_attribute(me, KEPT + name)
    swapped = []  # names that already hold the new binding's attribute
    try:
        for name, kind, field, values in columns:
            _write_point_attribute(me, STAGED + name, kind, field, values)
        obj[RECORD] = record
        for name in ATTRIBUTES:  # the swap: the earlier attribute aside, the staged one named
            if me.attributes.get(name) is not None:
                _rename_attribute(me, name, KEPT + name)
            _rename_attribute(me, STAGED + name, name)
            swapped.append(name)
    except BaseException:
        _undo_write(obj, swapped, earlier)
        raise
    for name in ATTRIBUTES:
        _remove_attribute(me, KEPT + name)


def _undo_write(obj, swapped: list[str], earlier: dict | None) -> None:
    """The earlier binding back after a failed ``_write_binding``: the new attributes (staged or
    already swapped in) removed, the kept ones named again, the earlier record restored."""
    me = obj.data
    for name in ATTRIBUTES:
        if name in swapped:
            _remove_attribute(me, name)  # the new one
        if me.attributes.get(KEPT + name) is not None:
            _remove_attribute(me, name)
            _rename_attribute(me, KEPT + name, name)
        _remove_attribute(me, STAGED + name)
    if earlier is None:
        obj.pop(RECORD, None)
    else:
        obj[RECORD] = earlier


def bind_object(obj, region: str = "face", landmarks_path: str | None = None, template=None,
                options: _binding.BindingOptions | None = None, registration_options=None,
                progress=None, landmark_set: str = "auto") -> dict:
    """Bind ``obj`` (a mesh object of any topology, units and transform) to the ICT template;
    ``region``: "face" (the face area, 9,409 vertices) or "head" (face, head and neck, 11,248);
    ``landmarks_path``: optional 68 iBUG points (or the 51 without the jaw: ``landmark_set``) on
    the mesh in its LOCAL coordinates. Binding again replaces the binding, and only once the new
    one is whole: on any failure (bad input, a registration that fails or gives NaN, an
    interruption) the object keeps its earlier binding, record and controls exactly as they were.
    Returns the short report. Raises InputError for bad input or a registration that cannot start
    or gives no usable binding."""
    mesh = world_mesh(obj)
    points = None
    if landmarks_path:
        local = base_coordinates(obj).astype(np.float64)
        points = read_scan_landmarks(landmarks_path, local, landmark_set)
        M = _matrix(obj)
        points = points @ M[:3, :3].T + M[:3, 3]
    template = templates.get(region) if template is None else template
    if progress:
        progress(0.1)
    head = _binding.bind_head(mesh, template, points, registration_options, options)
    if progress:
        progress(0.9)
    M = _matrix(obj)
    offset = object_offset(head.offset, _bound_triangle_normals(head), M)
    _check_new_binding(obj, head, offset)
    local = base_coordinates(obj)
    sample = _sample_indices(len(local))
    report = dict(head.report, region=region)
    record = {"format": FORMAT, "version": VERSION, "region": region, "n_template": int(head.n_template),
              "n_vertices": int(head.n_vertices), "template_to_world": head.to_mesh.ravel().tolist(),
              "matrix_world": M.ravel().tolist(), "sample_vertices": sample.tolist(),
              "sample_local": local[sample].astype(np.float64).ravel().tolist(),
              "report": json.dumps(report, separators=(",", ":"), default=float)}
    _write_binding(obj, _binding_columns(head, offset), record)
    return report


def read_binding(obj) -> _binding.HeadBinding:
    """The object's binding, with ``to_mesh`` mapping template-frame cm to the object's LOCAL
    frame and units now, and ``offset`` in those units (the attribute is in the object units of
    binding time; after a transform was applied it is rescaled, exact for a uniform scale).
    Raises InputError if it is not bound, the attributes are gone, or the mesh changed since
    binding."""
    if not is_bound(obj):
        raise InputError(f"object {obj.name!r} is not bound to the template: bind it first "
                         "(facetensor > Own Head > Bind Head)", path=obj.name)
    d = _stored(obj)
    if d.get("format") != FORMAT or int(d.get("version", 0)) > VERSION:
        raise InputError(f"object {obj.name!r}: its binding record is not one this facetensor reads")
    me = obj.data
    n = len(me.vertices)
    if int(d["n_vertices"]) != n or any(me.attributes.get(a) is None for a in ATTRIBUTES):
        raise InputError(f"object {obj.name!r} changed since it was bound (vertices added or removed, or the "
                         "binding attributes deleted); bind it again")
    corners = np.empty((3, n), np.int32)
    for k, name in enumerate(CORNERS):
        me.attributes[name].data.foreach_get("value", corners[k])
    bary = np.empty(n * 3, np.float32)
    me.attributes[BARYCENTRIC].data.foreach_get("vector", bary)
    weight = np.empty(n, np.float32)
    me.attributes[WEIGHT].data.foreach_get("value", weight)
    offset = np.empty(n, np.float32)
    me.attributes[OFFSET].data.foreach_get("value", offset)
    offset = offset.astype(np.float64)
    region = np.empty(n, np.int32)
    me.attributes[REGION].data.foreach_get("value", region)

    to_world = np.array(d["template_to_world"], np.float64).reshape(3, 3)
    M_bind = np.array(d["matrix_world"], np.float64).reshape(4, 4)
    if int(d.get("version", 1)) < 2:  # version 1 stored the offset in world units
        offset = offset / _uniform_scale(M_bind)
    M_now = _matrix(obj)
    sample = np.array(d["sample_vertices"], np.int64)
    was = np.array(d["sample_local"], np.float64).reshape(-1, 3)
    now = base_coordinates(obj)[sample].astype(np.float64)
    size = max(float(np.ptp(was, axis=0).max()), 1e-12)
    if np.abs(now - was).max() <= 1e-4 * size:
        M = M_bind  # the mesh as it was bound: its local frame then
    else:
        world_was = was @ M_bind[:3, :3].T + M_bind[:3, 3]
        world_now = now @ M_now[:3, :3].T + M_now[:3, 3]
        wsize = max(float(np.ptp(world_was, axis=0).max()), 1e-12)
        if np.abs(world_now - world_was).max() > 1e-4 * wsize:
            raise InputError(f"object {obj.name!r}: its rest shape changed since it was bound; bind it again",
                             path=obj.name)
        M = M_now  # a transform applied since binding: the same world shape in a new local frame
        offset = offset * (_uniform_scale(M_bind) / _uniform_scale(M_now))  # exact for uniform scales
    to_local = np.linalg.inv(M[:3, :3]) @ to_world
    return _binding.HeadBinding(corners.T, bary.reshape(-1, 3), weight, offset, region, int(d["n_template"]),
                                to_local, binding_report(obj))


# --- landmarks through the binding ---------------------------------------------------------------


def template_of(obj):
    """The registration template the bound ``obj`` was bound to (its record's region)."""
    return templates.get(_stored(obj).get("region", "face"))


def landmark_vertices(obj, template_vertices: np.ndarray, template=None) -> np.ndarray:
    """For each template vertex, the bound object's vertex nearest to it on the template (each
    vertex placed on the template by its binding: sum_c b_c V[corners_c]); the landmark sets on a
    head of another topology. Vertices that stay still (weight 0) are not chosen."""
    b = read_binding(obj)
    template = template or template_of(obj)
    V = template.mesh.vertices
    on_template = np.einsum("vc,vcd->vd", b.barycentric, V[b.corners])
    on_template[b.weight <= 0] = np.inf
    want = V[np.asarray(template_vertices, np.int64)]
    d = ((on_template[None, :, :] - want[:, None, :]) ** 2).sum(2)
    return d.argmin(1).astype(np.int64)
