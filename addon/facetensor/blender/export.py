"""Bake for Export: driven shape-key values into a shape-key action, for glTF and FBX.

Exporters carry shape-key *animation* (an action on the Key datablock, keyframes on
``key_blocks["..."].value``), not properties or drivers. ``bake_shape_keys`` samples
every animated shape key (driven by a control, or keyed) at each frame of the range
and writes the values into a new action on the Key. The drivers stay: in Blender
a driver overrides the action's value, so the .blend animates as before, and an
exporter that samples the scene reads the same values it would read from the
action. ``unbake_shape_keys`` puts the Key's previous action back and removes
the baked one. docs/export.md: the exporters' settings for Unity and Unreal.
"""
from __future__ import annotations

import bpy
import numpy as np

from ..errors import InputError
from .objects import fcurves_of

BAKED_ACTION = "_facetensor_baked_action"    # on the Key: the name of the action baked
PREVIOUS_ACTION = "_facetensor_previous_action"  # on the Key: the action it had before ("" none)
PREVIOUS_SLOT = "_facetensor_previous_slot"      # on the Key: that action's slot identifier (Blender 4.4+)


def _animated_blocks(key) -> list[str]:
    """Names of the key blocks whose value is driven or keyed (the reference key never is)."""
    anim = key.animation_data
    if anim is None:
        return []
    paths = {fc.data_path for fc in anim.drivers}
    if anim.action is not None:
        paths |= {fc.data_path for fc in fcurves_of(anim.action)}
    ref = key.reference_key.name
    return [b.name for b in key.key_blocks if b.name != ref and f'key_blocks["{b.name}"].value' in paths]


def sample_shape_keys(obj, frames) -> tuple[list[str], np.ndarray]:
    """(names, values (frames, keys)): every animated shape key's evaluated value at each frame."""
    key = obj.data.shape_keys if obj is not None and obj.type == "MESH" else None
    if key is None:
        raise InputError(f"object {getattr(obj, 'name', None)!r} has no shape keys to bake")
    names = _animated_blocks(key)
    if not names:
        raise InputError(f"object {obj.name!r} has no driven or keyed shape keys to bake")
    scene = bpy.context.scene
    current = scene.frame_current
    values = np.empty((len(frames), len(names)), np.float32)
    try:
        for i, f in enumerate(frames):
            scene.frame_set(int(f))
            evaluated = key.evaluated_get(bpy.context.evaluated_depsgraph_get())
            blocks = evaluated.key_blocks
            values[i] = [blocks[n].value for n in names]
    finally:
        scene.frame_set(current)
    return names, values


def _new_fcurve(action, key, data_path: str):
    if hasattr(action, "fcurve_ensure_for_datablock"):  # Blender 4.4+: layered actions with slots
        return action.fcurve_ensure_for_datablock(key, data_path)
    return action.fcurves.new(data_path, index=0, action_group="facetensor")


def _assignment(anim):
    """(action, slot) assigned to an AnimData (slot None before Blender 4.4's layered actions)."""
    return anim.action, getattr(anim, "action_slot", None)


def _previous(key):
    """(action, slot) the Key had before its bake, as recorded (None for what is gone)."""
    action = bpy.data.actions.get(key.get(PREVIOUS_ACTION) or "")
    identifier = key.get(PREVIOUS_SLOT) or ""
    slot = next((s for s in getattr(action, "slots", ()) if s.identifier == identifier), None)
    return action, slot


def _assign(anim, action, slot=None) -> None:
    anim.action = action
    if hasattr(anim, "action_slot") and action is not None:
        if slot is not None:
            anim.action_slot = slot
        elif anim.action_slot is None and len(action.slots):
            anim.action_slot = action.slots[0]


def _frames(start: int | None, end: int | None, step: int) -> list[int]:
    """The frames to sample: ``start..end`` (default: the scene's range) every ``step``, and the last."""
    scene = bpy.context.scene
    start = scene.frame_start if start is None else int(start)
    end = scene.frame_end if end is None else int(end)
    if end < start or step < 1:
        raise InputError(f"frame range {start}..{end} step {step}: needs start <= end and step >= 1")
    frames = list(range(start, end + 1, step))
    return frames if frames[-1] == end else frames + [end]


def _write_samples(action, key, names: list[str], frames: list[int], values: np.ndarray) -> None:
    """One F-curve per shape key in ``action``, linear keys at ``frames``."""
    for j, n in enumerate(names):
        fc = _new_fcurve(action, key, f'key_blocks["{n}"].value')
        fc.keyframe_points.add(len(frames))
        co = np.column_stack([np.asarray(frames, np.float32), values[:, j]]).ravel()
        fc.keyframe_points.foreach_set("co", co)
        fc.keyframe_points.foreach_set("interpolation", [1] * len(frames))  # LINEAR
        fc.update()


def _record_bake(key, action, previous, previous_slot) -> None:
    action.use_fake_user = False
    key[BAKED_ACTION] = action.name
    key[PREVIOUS_ACTION] = previous.name if previous is not None else ""
    key[PREVIOUS_SLOT] = previous_slot.identifier if previous is not None and previous_slot is not None else ""


def bake_shape_keys(obj, frame_start: int | None = None, frame_end: int | None = None,
                    step: int = 1, name: str | None = None):
    """Bake ``obj``'s animated shape-key values over ``frame_start..frame_end`` (default: the
    scene's range) into a new action assigned to its Key: one F-curve per shape key,
    linear keys on every ``step``-th frame and the last. The drivers and the controls'
    keyframes are kept; the Key's previous action is kept aside (``unbake_shape_keys``).
    Baking again replaces the earlier bake once the new one is whole: on any failure the
    earlier baked action, its assignment and the drivers are as they were. Returns the action."""
    frames = _frames(frame_start, frame_end, step)
    if obj is None or obj.type != "MESH" or obj.data.shape_keys is None:
        raise InputError(f"object {getattr(obj, 'name', None)!r} has no shape keys to bake")
    key = obj.data.shape_keys
    had_animation = key.animation_data is not None
    anim = key.animation_data or key.animation_data_create()
    assigned = _assignment(anim)
    baked_before = BAKED_ACTION in key.keys()
    earlier = bpy.data.actions.get(key[BAKED_ACTION]) if baked_before else None
    # the baked action must not feed a new bake: sample with the one before it
    previous, previous_slot = _previous(key) if baked_before else assigned
    wanted = name or f"{obj.name}_shape_keys_baked"
    action = None
    try:
        if baked_before:
            _assign(anim, previous, previous_slot)
        names, values = sample_shape_keys(obj, frames)
        action = bpy.data.actions.new(wanted)
        _assign(anim, action)
        _write_samples(action, key, names, frames, values)
    except BaseException:
        _assign(anim, *assigned)
        if action is not None:
            bpy.data.actions.remove(action)
        if not had_animation:
            key.animation_data_clear()
        raise
    if earlier is not None:
        bpy.data.actions.remove(earlier)
        action.name = wanted  # it took a .001 while the earlier bake had the name
    _record_bake(key, action, previous, previous_slot)
    return action


def unbake_shape_keys(obj) -> bool:
    """Undo ``bake_shape_keys``: the Key's previous action back, the baked one removed.
    Returns False when there was no bake."""
    key = obj.data.shape_keys if obj is not None and obj.type == "MESH" else None
    if key is None or BAKED_ACTION not in key.keys():
        return False
    baked = bpy.data.actions.get(key[BAKED_ACTION])
    previous, previous_slot = _previous(key)
    if key.animation_data is not None:
        _assign(key.animation_data, previous, previous_slot)
    if baked is not None:
        bpy.data.actions.remove(baked)
    for name in (BAKED_ACTION, PREVIOUS_ACTION, PREVIOUS_SLOT):
        key.pop(name, None)
    return True
