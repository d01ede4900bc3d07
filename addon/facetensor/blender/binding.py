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

Controls are written with ``blender.controls.add_controls``: the same shape keys, bounded
properties, Python-free drivers and records as on the ICT head. Nothing of the user's is changed.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace
from typing import Optional, Sequence

import bpy  # noqa: F401  (kept: this module is Blender-only and fails early outside it)
import numpy as np

from ..controls.families import ARKIT
from ..controls.records import ModelSource
from ..controls.specs import (
    ControlSpec,
    asm_control_specs,
    control_from_displacement,
    model_source,
    tensor_control_specs,
    two_class_spec,
)
from ..data import arkit as _arkit
from ..errors import InputError
from ..io.mesh import Mesh
from ..model import load_model
from ..model.asm import ShapeModel
from ..model.tensor import TensorModel
from ..model.two_class import TwoClassModel
from ..synthesise import binding as _binding
from .controls import ExpressionControl, add_controls
from .objects import base_coordinates

RECORD = "_facetensor_binding"
FORMAT = "facetensor-head-binding"
VERSION = 2  # 2: ft_bind_offset in object units (1: world units)
CORNERS = ("ft_bind_corner_0", "ft_bind_corner_1", "ft_bind_corner_2")
BARYCENTRIC, WEIGHT, OFFSET, REGION = "ft_bind_barycentric", "ft_bind_weight", "ft_bind_offset", "ft_bind_region"
ATTRIBUTES = CORNERS + (BARYCENTRIC, WEIGHT, OFFSET, REGION)
SAMPLE = 16  # vertices whose local position at binding time tells if the mesh or its transform changed
ICT_COUNTS = (6706, 9409, 11248, 26719)  # vertex counts of the ICT topology's regions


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


def _check_mesh(obj) -> None:
    if obj is None or obj.type != "MESH":
        raise InputError(f"binding a head needs a mesh object, got {getattr(obj, 'type', None)!r}")


def _matrix(obj) -> np.ndarray:
    return np.array(obj.matrix_world, np.float64).reshape(4, 4)


def world_mesh(obj) -> Mesh:
    """The object's rest shape (reference key or vertices) in world space, with its faces."""
    _check_mesh(obj)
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


def object_offset(world_offset: np.ndarray, world_normals: Optional[np.ndarray], M: np.ndarray) -> np.ndarray:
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


def _bound_triangle_normals(head: _binding.HeadBinding) -> Optional[np.ndarray]:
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
        raise
    for name in ATTRIBUTES:
        _remove_attribute(me, KEPT + name)


def bind_object(obj, region: str = "face", landmarks_path: Optional[str] = None, template=None,
                options: Optional[_binding.BindingOptions] = None, registration_options=None,
                progress=None, landmark_set: str = "auto") -> dict:
    """Bind ``obj`` (a mesh object of any topology, units and transform) to the ICT template;
    ``region``: "face" (the face area, 9,409 vertices) or "head" (face, head and neck, 11,248);
    ``landmarks_path``: optional 68 iBUG points (or the 51 without the jaw: ``landmark_set``) on
    the mesh in its LOCAL coordinates. Binding again replaces the binding, and only once the new
    one is whole: on any failure (bad input, a registration that fails or gives NaN, an
    interruption) the object keeps its earlier binding, record and controls exactly as they were.
    Returns the short report. Raises InputError for bad input or a registration that cannot start
    or gives no usable binding."""
    _check_mesh(obj)
    mesh = world_mesh(obj)
    points = None
    if landmarks_path:
        from .registration import read_scan_landmarks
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


def bound_specs(obj, specs: Sequence[ControlSpec], binding: Optional[_binding.HeadBinding] = None) \
        -> list[ControlSpec]:
    """Specs made for the template (displacements (n, 3) cm, ICT topology, n = 9,409 or 26,719)
    re-made for the bound object: each displacement carried through its binding, in its local
    frame and units."""
    binding = binding or read_binding(obj)
    if not specs:
        return []
    n = min(min(len(s.delta) for s in specs), binding.n_template)
    D = np.stack([np.asarray(s.delta, np.float32)[:n] for s in specs])
    moved = binding.transfer(D)
    return [replace(s, delta=np.ascontiguousarray(moved[i])) for i, s in enumerate(specs)]


def check_model_fits(obj, model) -> None:
    """Refuse, with what to do, a model whose vertex count cannot be the bound template's."""
    n = int(model.vertex_count)
    if n < 9409 and n not in ICT_COUNTS:
        raise InputError(f"the model ({model.source or 'file'}) has {n} vertices: not the ICT face area "
                         f"(9,409) or full head (26,719), so it cannot be carried through a binding")


def explain_mismatch(obj, model) -> None:
    """On an unbound object whose vertex count is not the model's: what to do, in the error."""
    n, m = len(obj.data.vertices), int(model.vertex_count)
    if n == m:
        return
    what = f"object {obj.name!r} has {n:,} vertices; the model ({model.source or 'file'}) was made for {m:,}"
    if n == 9409 and m == 26719:
        hint = ("the model is of full heads and this is the face area: train the model on the face area "
                "(simulate or register with --crop face, then train-*), or bind the head (Own Head > Bind Head)")
    elif n == 26719 and m == 9409:
        hint = ("the model is of the face area and this is the full head: bind the head (Own Head > Bind Head) "
                "to carry it over, or train on full heads")
    else:
        hint = "it is another topology: bind the head first (facetensor > Own Head > Bind Head), then add the controls"
    raise InputError(f"{what}: {hint}", path=obj.name)


def model_specs(model, source, *, name=None, expressions=True, transitions=(), transition_style="direction",
                asm_modes=None) -> list[ControlSpec]:
    """The specs of any model kind, as made for the model's own topology."""
    if isinstance(model, TwoClassModel):
        return [two_class_spec(model, name, source)]
    if isinstance(model, TensorModel):
        return tensor_control_specs(model, expressions, transitions, transition_style, source)
    if isinstance(model, ShapeModel):
        return asm_control_specs(model, asm_modes, name or "asm", source)
    raise InputError(f"a {type(model).__name__} has no Blender controls")


def add_bound_model_controls(obj, model, source: Optional[ModelSource] = None, replace: bool = False,
                             **kwargs) -> list[ExpressionControl]:
    """The controls of ``model`` (two-class, tensor, ASM on the ICT topology) on the bound ``obj``.
    ``kwargs``: as ``model_specs`` (name, expressions, transitions, transition_style, asm_modes)."""
    binding = read_binding(obj)
    check_model_fits(obj, model)
    specs = model_specs(model, source or model_source(model), **kwargs)
    if not specs:
        raise InputError("nothing to add: ask for expressions, transitions or modes")
    return add_controls(obj, bound_specs(obj, specs, binding), replace)


def add_bound_controls_from_file(obj, path, replace: bool = False, **kwargs):
    """Load any model file and add its controls to the bound ``obj``; returns (model, controls)."""
    model = load_model(path)
    if not isinstance(model, (TwoClassModel, TensorModel, ShapeModel)):
        raise InputError(f"{path}: a {type(model).__name__} has no Blender controls", path)
    return model, add_bound_model_controls(obj, model, model_source(model, path), replace, **kwargs)


# --- ARKit shapes ------------------------------------------------------------------------------


@dataclass(frozen=True)
class NamedKeySpec(ControlSpec):
    """A spec whose shape key has a name of its own (ARKit's, for retargeting by name) instead of
    ``ft_<name>``."""
    key: str = ""

    @property
    def shape_key_name(self) -> str:
        return self.key or super().shape_key_name


def arkit_specs(ict_model, names: Optional[Sequence[str]] = None) -> list[NamedKeySpec]:
    """One spec per ARKit blendshape the ICT model gives (``data.arkit``), on the ICT topology
    (cm): property ``facetensor_<arkitName>``, shape key ``<arkitName>``, range 0..1."""
    shapes = _arkit.arkit_shapes(ict_model.expression_names)
    if names is not None:
        unknown = [n for n in names if n not in shapes]
        if unknown:
            raise InputError(f"no ARKit shape {', '.join(map(repr, unknown))} in the ICT model; it has "
                             f"{', '.join(shapes)}")
        shapes = {n: shapes[n] for n in names}
    source = ModelSource("ict_arkit", learnt_from=str(getattr(ict_model, "source", "")))
    out = []
    for name, parts in shapes.items():
        delta = sum(ict_model.expression_delta(p).astype(np.float32) for p in parts)
        spec = control_from_displacement(name, delta, (0.0, 1.0), ARKIT, source,
                                         f"ARKit {name} (ICT {' + '.join(parts)}): 0 none, 1 full")
        out.append(NamedKeySpec(**{f: getattr(spec, f) for f in spec.__dataclass_fields__}, key=name))
    return out


def add_arkit_controls(obj, ict_model=None, names: Optional[Sequence[str]] = None,
                       replace: bool = False) -> list[ExpressionControl]:
    """The ARKit shapes as controls on ``obj``: through its binding when it is bound, else on the
    ICT topology itself (its vertex count a prefix of the ICT head: 9,409 face area or 26,719
    full head), its vertex order checked and the ICT's centimetres taken through the object's
    rest shape into its own frame and units, as every other family is."""
    from ..data.ict import load_ict
    _check_mesh(obj)
    model = load_ict() if ict_model is None else ict_model
    specs = arkit_specs(model, names)
    if is_bound(obj):
        return add_controls(obj, bound_specs(obj, specs), replace)
    n = len(obj.data.vertices)
    if n not in ICT_COUNTS:
        raise InputError(f"object {obj.name!r} has {n} vertices, not the ICT topology: bind it first "
                         "(facetensor > Own Head > Bind Head)", path=obj.name)
    from types import SimpleNamespace

    from .controls import check_correspondence, in_frame
    ict_head = SimpleNamespace(vertex_count=n, mean=np.asarray(model.neutral.vertices[:n], np.float64),
                               source="the ICT Face Model")
    frame = check_correspondence(obj, ict_head)
    return add_controls(obj, in_frame([replace_delta(s, s.delta[:n]) for s in specs], frame), replace)


def replace_delta(spec, delta):
    return replace(spec, delta=np.ascontiguousarray(delta, np.float32))


# --- landmarks through the binding ---------------------------------------------------------------


def landmark_vertices(obj, template_vertices: np.ndarray, template=None) -> np.ndarray:
    """For each template vertex, the bound object's vertex nearest to it on the template (each
    vertex placed on the template by its binding: sum_c b_c V[corners_c]); the landmark sets on a
    head of another topology. Vertices that stay still (weight 0) are not chosen."""
    b = read_binding(obj)
    template = template or templates.get(_stored(obj).get("region", "face"))
    V = template.mesh.vertices
    on_template = np.einsum("vc,vcd->vd", b.barycentric, V[b.corners])
    on_template[b.weight <= 0] = np.inf
    want = V[np.asarray(template_vertices, np.int64)]
    d = ((on_template[None, :, :] - want[:, None, :]) ** 2).sum(2)
    return d.argmin(1).astype(np.int64)


def add_bound_landmark_transfer(obj, source_neutral, source_expression, name: str = "transfer",
                                landmarks: str = "43", align: str = "similarity", max_intensity: float = 2.0,
                                replace: bool = False, template=None) -> ExpressionControl:
    """Landmark transfer onto a bound head: the field is made on the ICT template (its neutral,
    cm) from sources on the ICT topology (objects, files or arrays), then carried through the
    binding."""
    from ..controls.records import TransferSource
    from ..controls.specs import landmark_transfer_spec
    from ..data.landmark_sets import landmark_indices
    from ..synthesise.landmark_transfer import LandmarkTransfer
    from .landmarks import _source_landmarks, _source_shape

    b = read_binding(obj)
    template = template or templates.get(_stored(obj).get("region", "face"))
    base = template.mesh.vertices.astype(np.float64)
    indices = np.array(landmark_indices(landmarks), np.int64)
    transfer = LandmarkTransfer(base, indices)

    def on_template(source):  # an ICT-topology object (face area or full head) as its rest positions
        if getattr(source, "type", None) == "MESH" and len(source.data.vertices) in ICT_COUNTS:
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
    (control,) = add_controls(obj, bound_specs(obj, [spec], b), replace)
    return control
