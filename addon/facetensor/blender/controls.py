"""Controls in Blender: a shape key per direction, driven by one custom property.

Every control is
- a shape key ``ft_<name>`` holding the reference shape + one unit's displacement,
- a float property ``facetensor_<name>`` on the object, bounded to the model's
  ±3 sd range, keyframable and library-overridable,
- an AVERAGE driver from the property to the shape key's value: no Python,
  so it animates with auto-run scripts off and without the add-on installed,
- an entry in the object's record ``_facetensor_controls`` (family, shape key,
  range, source file and hash; ``facetensor.controls.records``).

What a control holds (its spec) comes from the bpy-free layer
``facetensor.controls``: any model kind's specs through ``controls.model_kinds``,
the ARKit shapes through ``controls.arkit``. This module places them on the object
(``blender.placement``: its own topology, or through its binding), writes them
(``add_controls``) and reads the record back. The families
(docs/blender-controls.md): expressions, transitions, ASM modes, landmark
transfers (blender/landmarks.py) and ARKit shapes. All keys are relative to the
reference key, so the controls add up.

Nothing the user made is changed: a name clash with a property or shape key
that facetensor did not make is an error unless ``replace=True``. Running it
again on the same controls updates them in place. Everything is checked
before anything is changed, and a failure half way rolls back the whole batch,
the record included.
"""
from __future__ import annotations

import keyword
from collections.abc import Sequence
from dataclasses import dataclass

import bpy
import numpy as np

from ..controls import records as _records
from ..controls.arkit import arkit_specs
from ..controls.carry import RestShape, first_vertices
from ..controls.families import (
    ASM_MODE,
    EXPRESSION,
    FAMILIES,
    LANDMARK,
    TRANSITION,
    TRANSITION_STYLES,
    family_from_legacy_text,
)
from ..controls.model_kinds import ControlRequest, load_control_model, model_specs
from ..controls.naming import MARK, PROPERTY_PREFIX, SHAPE_KEY_PREFIX, control_name, property_name, shape_key_name
from ..controls.records import RECORD_PROPERTY, ControlRecord, ModelSource
from ..controls.specs import (
    SLIDER_LIMIT,
    ControlSpec,
    asm_control_specs,
    check_batch,
    model_source,
    parse_pairs,
    tensor_control_specs,
)
from ..data.ict import TOPOLOGY_SIZES, load_ict
from ..errors import InputError
from ..model.asm import ShapeModel
from ..model.tensor import TensorModel
from ..model.two_class import TwoClassModel
from .objects import base_coordinates, check_mesh, fcurves_of, remove_fcurve
from .placement import check_correspondence, placed, through_binding

__all__ = [
    "ASM_MODE", "EXPRESSION", "FAMILIES", "GROUPS", "LANDMARK", "MARK", "PROPERTY_PREFIX", "SHAPE_KEY_PREFIX",
    "SLIDER_LIMIT", "TRANSITION", "TRANSITION_STYLES", "add_arkit_controls", "add_asm_controls", "add_controls",
    "add_controls_from_file", "add_expression_control", "add_model_controls", "add_tensor_controls",
    "asm_control_specs", "check_correspondence", "Control", "control_family", "control_group", "control_name",
    "control_records", "controls_by_family", "controls_by_group", "controls_of", "ControlSpec", "ExpressionControl",
    "is_facetensor_property", "key_controls", "parse_pairs", "remove_control", "remove_controls",
    "remove_expression_control", "remove_shape_key", "reset_controls", "tensor_control_specs",
]


@dataclass(frozen=True)
class ExpressionControl:
    """A control on an object: its property, shape key, range and family."""
    property_name: str
    shape_key_name: str
    range: tuple[float, float]
    family: str = EXPRESSION

    @property
    def group(self) -> str:
        """The family, by its facetensor 0.1.0 name."""
        return self.family


# --- reading: which properties are controls, of which family ------------------------------


def _stored_record(obj) -> dict | None:
    """The record property as plain Python (None if absent)."""
    if obj is None or RECORD_PROPERTY not in obj.keys():
        return None
    value = obj[RECORD_PROPERTY]
    return value.to_dict() if hasattr(value, "to_dict") else value


def control_records(obj) -> dict[str, ControlRecord]:
    """The record of every control on ``obj`` that has one, by property name."""
    return _records.read_records(_stored_record(obj))


def _description(obj, prop: str) -> str:
    if prop not in obj.keys():
        return ""
    try:
        return str(obj.id_properties_ui(prop).as_dict().get("description", ""))
    except TypeError:  # not a number property, so not ours
        return ""


def _is_number(obj, prop: str) -> bool:
    value = obj.get(prop)
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _family(obj, prop: str, records: dict) -> str | None:
    """The family from the record; without one (facetensor 0.1.0), from the tooltip; None: not ours."""
    if prop not in obj.keys() or not _is_number(obj, prop):
        return None
    if prop in records:
        return records[prop].family
    text = _description(obj, prop)
    return family_from_legacy_text(text[len(MARK):]) if text.startswith(MARK) else None


def is_facetensor_property(obj, prop: str) -> bool:
    return _family(obj, prop, control_records(obj)) is not None


def controls_of(obj) -> list[str]:
    """Names of the facetensor control properties on ``obj``, in the order they were added."""
    records = control_records(obj)
    return [p for p in obj.keys() if p.startswith(PROPERTY_PREFIX) and _family(obj, p, records) is not None]


def control_family(obj, prop: str) -> str | None:
    """The family of a facetensor control (``"expression"``, ``"transition"``, ``"asm_mode"``,
    ``"landmark"``), else None. Read from the object's record; a control without one (made by
    facetensor 0.1.0) is read from its tooltip, "facetensor: <family> ..."."""
    return _family(obj, prop, control_records(obj))


def controls_by_family(obj) -> dict[str, list[str]]:
    """The facetensor controls of ``obj`` by family, each list in the order they were added."""
    records = control_records(obj)
    out = {f: [] for f in FAMILIES}
    for p in obj.keys():
        if p.startswith(PROPERTY_PREFIX):
            family = _family(obj, p, records)
            if family is not None:
                out.setdefault(family, []).append(p)
    return out


def _driver_fcurve(key, key_name: str):
    path = f'key_blocks["{key_name}"].value'
    if key and key.animation_data:
        for fc in key.animation_data.drivers:
            if fc.data_path == path:
                return fc
    return None


def _driven_by(key, key_name: str, obj, prop: str) -> bool:
    fc = _driver_fcurve(key, key_name)
    if fc is None:
        return False
    return any(t.id == obj and t.data_path == f'["{prop}"]'
               for v in fc.driver.variables for t in v.targets)


# --- the model kinds (controls.model_kinds) -----------------------------------------------


def add_model_controls(obj, model, request: ControlRequest | None = None, replace: bool = False,
                       source: ModelSource | None = None) -> list[ExpressionControl]:
    """Add (or update) the controls of any model kind (``controls.model_kinds``) on ``obj``: a head
    on the model's topology, or one bound to the template (``blender.placement``). ``source``: the
    model's record (``facetensor.controls.model_source(model, path)``; default: not from a file)."""
    specs = model_specs(model, source, request or ControlRequest())
    return add_controls(obj, placed(obj, specs, model), replace)


def add_expression_control(obj, model: TwoClassModel, name: str | None = None, replace: bool = False,
                           source: ModelSource | None = None) -> ExpressionControl:
    """Add (or update) the control for a two-class ``model`` on mesh object ``obj``; see the module doc.

    A model from ``neutral`` is an expression control; one between two other
    classes is listed with the transitions.
    """
    (control,) = add_model_controls(obj, model, ControlRequest(name=name), replace, source)
    return control


def add_tensor_controls(obj, model: TensorModel, expressions=True, transitions=(),
                        transition_style: str = "direction", replace: bool = False,
                        source: ModelSource | None = None) -> list[ExpressionControl]:
    """Add (or update) the controls of a tensor model on ``obj`` in one step.

    ``expressions``: True for one control per expression (every class but the
    neutral, ``facetensor_<expression>`` from ``model.pair(neutral, e)``),
    False for none, or a list of names. ``transitions``: none by default,
    ``"all"`` for every pair of expressions (the neutral excluded, each from the
    earlier class to the later in ``model.classes``), a list of (from, to)
    pairs, or text ``"surprise:sadness, anger:fear"``; each is a control
    ``facetensor_<from>_to_<to>`` whose key is, with
    ``transition_style="direction"``, ``model.pair(from, to).delta`` (the
    paper's walk, added to the ``from`` expression) or, with ``"blend"``, the
    difference of the two expression keys (with ``from`` at 1, the transition at 1
    is exactly ``to`` at 1). Ranges are each direction's ±3 sd range.
    """
    request = ControlRequest(expressions=expressions, transitions=transitions, transition_style=transition_style)
    return add_model_controls(obj, model, request, replace, source)


def add_asm_controls(obj, model: ShapeModel, modes=None, name: str = "asm", replace: bool = False,
                     source: ModelSource | None = None) -> list[ExpressionControl]:
    """Add (or update) ASM mode sliders: ``facetensor_<name>_mode_<m>`` for mode m = 1, 2, ...

    Mode 1 is ``model.modes[0]``, the largest. The property is in units of
    √λ_m and bounded to ±3; its key holds √λ_m · mode_m, so 3 is the paper's
    +3√λ limit. ``modes``: None for all, an int for the leading ones, or a
    list of mode numbers.
    """
    return add_model_controls(obj, model, ControlRequest(name=name, asm_modes=modes), replace, source)


def add_controls_from_file(obj, path, *, name: str | None = None, expressions=True, transitions=(),
                           transition_style: str = "direction", asm_modes=None,
                           replace: bool = False) -> tuple[object, list[ExpressionControl]]:
    """Load any model file and add its controls; returns (model, controls).

    A two-class file gives one expression control (named ``name`` or after its
    classes), a tensor file its expressions and transitions, an ASM file its
    mode sliders (``name`` is their prefix, default ``asm``). The record names the
    file and its sha256.
    """
    model = load_control_model(path)
    request = ControlRequest(name, expressions, transitions, transition_style, asm_modes)
    return model, add_model_controls(obj, model, request, replace, model_source(model, path))


def add_arkit_controls(obj, ict_model=None, names: Sequence[str] | None = None,
                       replace: bool = False) -> list[ExpressionControl]:
    """The ARKit shapes (``controls.arkit``) as controls on ``obj``: on the ICT topology itself
    (its vertex count a prefix of the ICT head: 9,409 face area or 26,719 full head, its vertex
    order checked) or through its binding, the ICT's centimetres taken into the object's own
    frame and units, as every other family is."""
    check_mesh(obj, "ARKit shapes")
    model = load_ict() if ict_model is None else ict_model
    specs = arkit_specs(model, names)
    shape = RestShape(np.asarray(model.neutral.vertices, np.float64), "the ICT Face Model")
    n = len(obj.data.vertices)
    if n in TOPOLOGY_SIZES:  # the ICT topology itself: its first n vertices (placed checks their order)
        specs, shape = first_vertices(specs, n), RestShape(shape.mean[:n], shape.source)
    elif not through_binding(obj, TOPOLOGY_SIZES):
        raise InputError(f"object {obj.name!r} has {n} vertices, not the ICT topology: bind it first "
                         "(facetensor > Own Head > Bind Head)", path=obj.name)
    return add_controls(obj, placed(obj, specs, shape), replace)


# --- writing a batch ---------------------------------------------------------------------


def _check_batch(obj, specs: Sequence[ControlSpec], replace: bool) -> None:
    """Every check, before anything is changed."""
    check_mesh(obj, "controls")
    check_batch(specs, len(obj.data.vertices))
    key = obj.data.shape_keys
    if key is not None and not key.use_relative:
        raise InputError(f"object {obj.name!r} has absolute shape keys (Relative is off); "
                         "facetensor controls are relative shape keys")
    _records.check_writable(_stored_record(obj), f"object {obj.name!r}")
    if replace:
        return
    clashes = []
    for s in specs:
        prop, key_name = s.property_name, s.shape_key_name
        if prop in obj.keys() and not is_facetensor_property(obj, prop):
            clashes.append(f"a property {prop!r}")
        if key is not None and key_name in key.key_blocks and not _driven_by(key, key_name, obj, prop):
            clashes.append(f"a shape key {key_name!r}")
    if clashes:
        raise InputError(f"object {obj.name!r} already has {', '.join(clashes)} that facetensor did not "
                         "make; choose another name or pass replace=True")
    records = control_records(obj)
    others = [f"{s.property_name!r} (from {_source_label(records[s.property_name].source)})"
              for s in specs if s.property_name in records
              and _other_model(records[s.property_name].source, s.source)]
    if others:
        raise InputError(f"object {obj.name!r} has {', '.join(others)} made from another model than "
                         f"{_source_label(specs[0].source)}; tick Replace (replace=True) to take them over, "
                         "or choose another name")


def _other_model(old, new) -> bool:
    """Whether two model sources are different model files (both hashed, different content)."""
    return (isinstance(old, ModelSource) and isinstance(new, ModelSource) and bool(old.sha256)
            and bool(new.sha256) and old.sha256 != new.sha256)


def _source_label(source) -> str:
    if isinstance(source, ModelSource) and source.file:
        return f"{source.file}, sha256 {source.sha256[:12]}"
    return "a model not read from a file" if isinstance(source, ModelSource) else "a landmark transfer"


def add_controls(obj, specs: Sequence[ControlSpec], replace: bool = False) -> list[ExpressionControl]:
    """Write controls onto the mesh object ``obj``: for each spec (``facetensor.controls``, e.g.
    ``control_from_displacement``) its shape key, property, driver and record entry.

    The displacements are taken as made for this very object: a model's caller checks
    the correspondence first (``check_correspondence``). Everything is checked before
    anything changes; a failure half way restores the object as it was."""
    _check_batch(obj, specs, replace)
    undo = [_restorer_of_record(obj)]
    out = []
    try:
        base = base_coordinates(obj)
        key = obj.data.shape_keys
        if key is None:
            obj.shape_key_add(name="Basis", from_mix=False)
            undo.append(lambda: _remove_all_shape_keys(obj))
            key = obj.data.shape_keys
        if RECORD_PROPERTY not in obj.keys():
            obj[RECORD_PROPERTY] = _records.empty_record()
        entries = obj[RECORD_PROPERTY]["controls"]
        for s in specs:
            out.append(_apply(obj, key, base, s, undo))
            entries[s.property_name] = s.record.to_dict()
    except Exception:
        for step in reversed(undo):
            step()
        raise
    obj.data.update()
    return out


def _apply(obj, key, base: np.ndarray, s: ControlSpec, undo: list) -> ExpressionControl:
    prop, key_name = s.property_name, s.shape_key_name
    lo, hi = s.range
    ours = is_facetensor_property(obj, prop)
    block = key.key_blocks.get(key_name)
    rebuilt = not ours or block is None  # a deleted property or key leaves a dead driver behind
    if block is None:
        block = obj.shape_key_add(name=key_name, from_mix=False)
        undo.append(lambda: remove_shape_key(obj, key.key_blocks[key_name]))
    else:
        undo.append(_restorer_of_block(block))
    block.relative_key = key.reference_key
    block.data.foreach_set("co", (base + s.delta).astype(np.float32, copy=False).ravel())
    block.slider_max = SLIDER_LIMIT  # widen first: each bound is limited by the other
    block.slider_min, block.slider_max = lo, hi

    if prop in obj.keys():
        undo.append(_restorer_of_property(obj, prop))
    else:
        undo.append(lambda: obj.pop(prop, None))
    if not ours:
        obj[prop] = 0.0
    elif not (lo <= obj[prop] <= hi):
        obj[prop] = float(np.clip(obj[prop], lo, hi))
    obj.id_properties_ui(prop).update(
        min=lo, max=hi, soft_min=lo, soft_max=hi, default=0.0, precision=3, step=1,
        description=s.description)
    obj.property_overridable_library_set(f'["{prop}"]', True)

    fc = _driver_fcurve(key, key_name)
    if rebuilt or fc is None or not fc.driver.is_valid or not _driven_by(key, key_name, obj, prop):
        # Blender does not revive a driver whose target went missing: it is made afresh (an
        # invalid one of ours, or with replace=True someone else's)
        if fc is not None:
            block.driver_remove("value")
        _add_driver(block, obj, prop, s.name)
        undo.append(lambda: block.driver_remove("value"))
    # else: ours and working, kept as it is
    return ExpressionControl(prop, key_name, (lo, hi), s.family)


def _restorer_of_record(obj):
    value = _stored_record(obj)

    def restore():
        if value is None:
            obj.pop(RECORD_PROPERTY, None)
        else:
            obj[RECORD_PROPERTY] = value
    return restore


def _restorer_of_block(block):
    co = np.empty(len(block.data) * 3, np.float32)
    block.data.foreach_get("co", co)
    state = (block.relative_key, block.slider_min, block.slider_max)

    def restore():
        block.data.foreach_set("co", co)
        block.slider_max = SLIDER_LIMIT
        block.relative_key, block.slider_min, block.slider_max = state
    return restore


def _restorer_of_property(obj, prop: str):
    value = obj[prop]
    value = value.to_dict() if hasattr(value, "to_dict") else value
    try:
        ui = obj.id_properties_ui(prop).as_dict()
    except TypeError:
        ui = None

    def restore():
        obj[prop] = value
        if ui is not None:
            ui.pop("subtype", None)  # only valid for some types, never changed here
            obj.id_properties_ui(prop).clear()
            obj.id_properties_ui(prop).update(**ui)
    return restore


def _variable_name(name: str) -> str:
    """A valid driver variable name (Blender flags names that start with a digit, or keywords)."""
    return name if name.isidentifier() and not keyword.iskeyword(name) and len(name) < 64 else "value"


def _add_driver(block, obj, prop: str, var_name: str) -> None:
    fc = block.driver_add("value")
    for m in list(fc.modifiers):
        fc.modifiers.remove(m)
    drv = fc.driver
    drv.type = "AVERAGE"  # the mean of one variable: the property itself, no Python
    var = drv.variables.new()
    var.name = _variable_name(var_name)
    var.type = "SINGLE_PROP"
    var.targets[0].id_type = "OBJECT"
    var.targets[0].id = obj
    var.targets[0].data_path = f'["{prop}"]'


def _remove_all_shape_keys(obj) -> None:
    obj.shape_key_clear()


def remove_shape_key(obj, block) -> None:
    """Remove the shape key ``block`` of ``obj`` with every driver on it (its value, mute, range...).

    Blender 4.x/5.0's ``Object.shape_key_remove`` frees the key's drivers itself
    (``BKE_object_shapekey_remove`` -> ``BKE_animdata_drivers_remove_for_rna_struct``) but,
    unlike the Shape Keys panel's operator, does not ask for the depsgraph's relations to be
    rebuilt: the depsgraph keeps evaluating the freed F-curves and bpy 5.0.1 segfaults in
    ``BKE_animsys_eval_driver`` at the next evaluation. ``driver_remove`` does ask for the
    rebuild, so the drivers go through it first; Blender 3.x, which leaves them behind
    pointing at nothing, gets no dead drivers either."""
    key = obj.data.shape_keys
    prefix = block.path_from_id() + "."
    anim = key.animation_data
    paths = {fc.data_path for fc in (anim.drivers if anim else []) if fc.data_path.startswith(prefix)}
    for path in sorted(paths):
        block.driver_remove(path[len(prefix):])
    obj.shape_key_remove(block)


def remove_expression_control(obj, name: str) -> None:
    """Remove a control facetensor made (property, driver, shape key, record entry); others are left alone."""
    prop = property_name(name)
    if not is_facetensor_property(obj, prop):
        raise InputError(f"object {obj.name!r} has no facetensor control {name!r}")
    records = control_records(obj)  # an ARKit key is named as Apple spells it, not ft_<name>
    key_name = records[prop].shape_key if prop in records else shape_key_name(name)
    key = obj.data.shape_keys
    if key and _driven_by(key, key_name, obj, prop):
        remove_shape_key(obj, key.key_blocks[key_name])
    del obj[prop]
    stored = _stored_record(obj)
    if _records.is_ours(stored) and prop in stored["controls"]:
        if len(stored["controls"]) == 1:
            del obj[RECORD_PROPERTY]
        else:
            del obj[RECORD_PROPERTY]["controls"][prop]


remove_control = remove_expression_control


# --- managing the controls on an object ---------------------------------------------------


def _chosen(obj, family: str | None) -> list[str]:
    if family is None:
        return controls_of(obj)
    if family not in FAMILIES:
        raise InputError(f"control family {family!r} is not one of {', '.join(FAMILIES)}")
    return controls_by_family(obj).get(family, [])


def reset_controls(obj, family: str | None = None) -> list[str]:
    """Every facetensor control of ``obj`` (or of one ``family``) back to 0, its rest shape;
    returns their property names. Keyframes are left alone (the next frame change reads them)."""
    props = _chosen(obj, family)
    for prop in props:
        obj[prop] = 0.0
    obj.update_tag()
    return props


def key_controls(obj, frame: int | None = None, family: str | None = None) -> list[str]:
    """Keyframe every facetensor control of ``obj`` (or of one ``family``) at ``frame`` (default: the
    scene's current frame) with its current value; returns their property names."""
    frame = bpy.context.scene.frame_current if frame is None else int(frame)
    props = _chosen(obj, family)
    for prop in props:
        obj.keyframe_insert(f'["{prop}"]', frame=frame)
    return props


def remove_controls(obj, family: str | None = None, names: Sequence[str] | None = None) -> list[str]:
    """Remove facetensor controls (property, driver, shape key, record entry): ``names`` (control
    names such as "happiness", or property names), else every one of ``family``, else all.
    Their keyframes go with the property. Returns the property names removed."""
    if names is not None:
        props = [n if n.startswith(PROPERTY_PREFIX) else property_name(n) for n in names]
        missing = [p for p in props if not is_facetensor_property(obj, p)]
        if missing:
            raise InputError(f"object {obj.name!r} has no facetensor control {', '.join(map(repr, missing))}")
    else:
        props = _chosen(obj, family)
    for prop in props:
        _remove_fcurves_of(obj, prop)
        remove_expression_control(obj, prop[len(PROPERTY_PREFIX):])
    obj.data.update()
    return props


def _remove_fcurves_of(obj, prop: str) -> None:
    """The property's keyframes: they would animate nothing once the property is gone."""
    action = obj.animation_data.action if obj.animation_data else None
    if action is None:
        return
    path = f'["{prop}"]'
    for fc in [fc for fc in fcurves_of(action) if fc.data_path == path]:
        remove_fcurve(action, fc)


# --- the names of facetensor 0.1.0, kept for the scripts written for it ----------------------

GROUPS = FAMILIES
Control = ExpressionControl
control_group = control_family
controls_by_group = controls_by_family
