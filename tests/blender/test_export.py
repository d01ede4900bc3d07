"""Bake for Export: the driven shape keys baked into a shape-key action travel in glTF and
FBX (re-imported with Blender's own importers), and the .blend keeps its drivers."""
import os

import bpy
import numpy as np
import pytest

from .helpers import addon_module, driver_report, tensor_model
from .test_controls import fixture_head
from .test_tensor_controls import artist_head_without_lookalike

FRAMES = (1, 6, 11, 16, 21)
ANIMATION = {"facetensor_happiness": [(1, 0.0), (11, 1.0), (21, 0.0)],
             "facetensor_anger": [(1, 0.0), (21, 0.6)]}


def linear(keys, frame):
    xs, ys = zip(*keys, strict=True)
    return float(np.interp(frame, xs, ys))


@pytest.fixture(scope="module")
def tensor_file(ft, tmp_path_factory):
    base = ft.objects.base_coordinates(fixture_head()).copy()
    path = str(tmp_path_factory.mktemp("export") / "tensor.npz")
    tensor_model(addon_module(ft, "model.tensor"), base, np.random.default_rng(40)).save(path)
    return path


def animated_head(ft, tensor_file):
    obj = artist_head_without_lookalike()
    assert bpy.ops.facetensor.add_model_controls(filepath=tensor_file, expressions=True) == {"FINISHED"}
    for prop, keys in ANIMATION.items():
        for frame, value in keys:
            obj[prop] = value
            obj.keyframe_insert(f'["{prop}"]', frame=frame)
    for fc in addon_module(ft, "blender.objects").fcurves_of(obj.animation_data.action):
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 21
    return obj


def driven_values(obj, frames=FRAMES):
    """{shape key: [value at each frame]} as Blender evaluates them."""
    out = {}
    for f in frames:
        bpy.context.scene.frame_set(f)
        key = obj.data.shape_keys.evaluated_get(bpy.context.evaluated_depsgraph_get())
        for b in key.key_blocks[1:]:
            out.setdefault(b.name, []).append(b.value)
    return out


def test_bake_writes_a_shape_key_action_and_keeps_the_drivers(ft, tensor_file):
    obj = animated_head(ft, tensor_file)
    drivers_before = driver_report(obj.data.shape_keys)
    before = driven_values(obj)
    assert before["ft_happiness"] == pytest.approx([linear(ANIMATION["facetensor_happiness"], f) for f in FRAMES])
    assert bpy.ops.facetensor.bake_for_export() == {"FINISHED"}
    key = obj.data.shape_keys
    action = key.animation_data.action
    curves = {fc.data_path: fc for fc in addon_module(ft, "blender.objects").fcurves_of(action)}
    # every driven key (ours) and keyed or driven key (the artist's) is baked, frame by frame
    assert 'key_blocks["ft_happiness"].value' in curves and 'key_blocks["artist_brow_up"].value' in curves
    for name, values in before.items():
        fc = curves.get(f'key_blocks["{name}"].value')
        if fc is not None:
            assert len(fc.keyframe_points) == 21
            assert [fc.evaluate(f) for f in FRAMES] == pytest.approx(values, abs=1e-6)
    assert driver_report(key) == drivers_before  # the .blend keeps its drivers
    after = driven_values(obj)  # pytest 9.2's approx compares no dict of lists: key by key
    assert after.keys() == before.keys()
    for name, values in before.items():
        assert after[name] == pytest.approx(values), name
    obj["facetensor_happiness"] = 0.0  # the controls still drive the face
    obj.keyframe_delete('["facetensor_happiness"]', frame=11)
    assert bpy.ops.facetensor.bake_for_export() == {"FINISHED"}  # baking again replaces the bake
    assert len([a for a in bpy.data.actions if a.name.endswith("_shape_keys_baked")]) == 1
    assert bpy.ops.facetensor.bake_for_export(remove=True) == {"FINISHED"}
    assert key.animation_data.action is None and not [a for a in bpy.data.actions if "baked" in a.name]


def _enable(module):
    import addon_utils
    try:
        addon_utils.enable(module, default_set=False)
    except Exception as e:  # pragma: no cover
        pytest.skip(f"Blender's {module} cannot be enabled here: {e}")
    if not (hasattr(bpy.ops.export_scene, "gltf" if "gltf" in module else "fbx")):
        pytest.skip(f"this Blender has no {module} exporter")


def export_and_reimport(ft, tensor_file, tmp_path, fmt):
    obj = animated_head(ft, tensor_file)
    assert bpy.ops.facetensor.bake_for_export() == {"FINISHED"}
    expected = driven_values(obj)
    names = [b.name for b in obj.data.shape_keys.key_blocks[1:]]
    for o in bpy.context.view_layer.objects:
        o.select_set(o == obj)
    path = str(tmp_path / f"head.{fmt}")
    if fmt == "glb":
        _enable("io_scene_gltf2")
        assert bpy.ops.export_scene.gltf(filepath=path, export_format="GLB", use_selection=True,
                                         export_morph=True, export_animations=True) == {"FINISHED"}
    else:
        _enable("io_scene_fbx")
        assert bpy.ops.export_scene.fbx(filepath=path, use_selection=True, bake_anim=True,
                                        bake_anim_use_nla_strips=False, bake_anim_use_all_actions=False,
                                        bake_anim_simplify_factor=0.0, add_leaf_bones=False) == {"FINISHED"}
    assert os.path.getsize(path) > 0
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.context.scene.render.fps = 24
    if fmt == "glb":
        if bpy.app.version < (4, 0, 0) and "bool" not in np.__dict__:  # Blender 3.4's glTF importer
            # still says np.bool, which numpy 1.24 removed
            np.bool = bool
        assert bpy.ops.import_scene.gltf(filepath=path) == {"FINISHED"}
    else:
        # anim_offset: Blender's FBX importer otherwise starts the animation one frame late
        assert bpy.ops.import_scene.fbx(filepath=path, anim_offset=0.0) == {"FINISHED"}
    (imported,) = [o for o in bpy.data.objects if o.type == "MESH"]
    assert imported.data.shape_keys is not None
    return names, expected, imported


@pytest.mark.parametrize("fmt", ["glb", "fbx"])
def test_the_animation_travels_in_gltf_and_fbx(ft, tensor_file, tmp_path, fmt):
    names, expected, imported = export_and_reimport(ft, tensor_file, tmp_path, fmt)
    got_names = [b.name for b in imported.data.shape_keys.key_blocks[1:]]
    assert got_names == names  # the morph targets keep the shape keys' names
    curves = addon_module(ft, "blender.objects").fcurves_of(imported.data.shape_keys.animation_data.action)
    assert min(fc.keyframe_points[0].co[0] for fc in curves) == pytest.approx(1.0)  # frame 1 is frame 1
    got = driven_values(imported)
    for name in ("ft_happiness", "ft_anger", "ft_fear"):
        assert got[name] == pytest.approx(expected[name], abs=2e-3), name
    assert max(got["ft_happiness"]) == pytest.approx(1.0, abs=2e-3)


def read_glb(path):
    """(json, binary chunk) of a .glb file, as an engine reads it."""
    import json
    import struct
    with open(path, "rb") as f:
        data = f.read()
    magic, _, _ = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF"
    length, kind = struct.unpack_from("<I4s", data, 12)
    doc = json.loads(data[20:20 + length])
    binary = data[28 + length:]
    return doc, binary


def accessor(doc, binary, index):
    a = doc["accessors"][index]
    view = doc["bufferViews"][a["bufferView"]]
    width = {"SCALAR": 1, "VEC3": 3}[a["type"]]
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    return np.frombuffer(binary, np.float32, a["count"] * width, start).reshape(a["count"], width)


def test_the_gltf_file_holds_named_morph_targets_and_their_weights(ft, tensor_file, tmp_path):
    """What Unity or Unreal read: target names in mesh.extras.targetNames, one weights channel."""
    obj = animated_head(ft, tensor_file)
    assert bpy.ops.facetensor.bake_for_export() == {"FINISHED"}
    expected = driven_values(obj, range(1, 22))
    names = [b.name for b in obj.data.shape_keys.key_blocks[1:]]
    for o in bpy.context.view_layer.objects:
        o.select_set(o == obj)
    _enable("io_scene_gltf2")
    path = str(tmp_path / "head.glb")
    assert bpy.ops.export_scene.gltf(filepath=path, export_format="GLB", use_selection=True,
                                     export_morph=True, export_animations=True) == {"FINISHED"}
    doc, binary = read_glb(path)
    (mesh,) = doc["meshes"]
    assert mesh["extras"]["targetNames"] == names
    (animation,) = doc["animations"]
    (channel,) = [c for c in animation["channels"] if c["target"]["path"] == "weights"]
    sampler = animation["samplers"][channel["sampler"]]
    times = accessor(doc, binary, sampler["input"])[:, 0]
    weights = accessor(doc, binary, sampler["output"])[:, 0].reshape(len(times), len(names))
    fps = bpy.context.scene.render.fps
    frames = np.rint(times * fps).astype(int)  # the exporter writes frame f at f / fps seconds
    assert list(frames) == list(range(1, 22))
    for j, name in enumerate(names):
        np.testing.assert_allclose(weights[:, j], expected[name], atol=1e-4, err_msg=name)


def bake_state(ft, obj):
    """The Key's assigned action (and slot), every action's F-curves and keyframes, the bake's
    record, the drivers and the scene's frame."""
    fcurves_of = addon_module(ft, "blender.objects").fcurves_of
    key = obj.data.shape_keys
    anim = key.animation_data
    slot = getattr(anim, "action_slot", None) if anim is not None else None
    actions = {}
    for a in bpy.data.actions:
        curves = {}
        for fc in fcurves_of(a):
            co = np.empty(len(fc.keyframe_points) * 2, np.float32)
            fc.keyframe_points.foreach_get("co", co)
            curves[fc.data_path] = co.tolist()
        actions[a.name] = curves
    return {"assigned": (anim.action.name if anim and anim.action else None,
                         slot.identifier if slot is not None else None),
            "actions": actions, "drivers": driver_report(key),
            "record": {k: key[k] for k in key.keys() if k.startswith("_facetensor")},
            "frame": bpy.context.scene.frame_current}


def test_a_failed_bake_keeps_the_earlier_bake(ft, tensor_file, monkeypatch):
    export = addon_module(ft, "blender.export")
    obj = animated_head(ft, tensor_file)
    bpy.context.scene.frame_set(4)
    nothing_yet = bake_state(ft, obj)
    new_fcurve = export._new_fcurve

    def fail_at(n, error):
        calls = []

        def failing(*args):
            calls.append(args)
            if len(calls) == n:
                raise error("forced by the test")
            return new_fcurve(*args)
        monkeypatch.setattr(export, "_new_fcurve", failing)

    fail_at(3, ValueError)  # a first bake failing half way: no action left behind, none assigned
    with pytest.raises(RuntimeError, match="forced by the test"):  # the operator reports it and cancels
        bpy.ops.facetensor.bake_for_export()
    assert bake_state(ft, obj) == nothing_yet

    monkeypatch.setattr(export, "_new_fcurve", new_fcurve)
    assert bpy.ops.facetensor.bake_for_export() == {"FINISHED"}
    obj.keyframe_delete('["facetensor_happiness"]', frame=11)  # the animation changes, then re-baking fails
    baked = bake_state(ft, obj)
    assert baked["assigned"][0].endswith("_shape_keys_baked")

    fail_at(3, ValueError)
    with pytest.raises(RuntimeError, match="forced by the test"):
        bpy.ops.facetensor.bake_for_export()
    assert bake_state(ft, obj) == baked
    fail_at(1, RuntimeError)
    with pytest.raises(RuntimeError):
        export.bake_shape_keys(obj)
    assert bake_state(ft, obj) == baked
    fail_at(5, KeyboardInterrupt)  # an interruption
    with pytest.raises(KeyboardInterrupt):
        export.bake_shape_keys(obj)
    assert bake_state(ft, obj) == baked

    monkeypatch.setattr(export, "_new_fcurve", new_fcurve)

    def no_sampling(*args):
        raise ValueError("forced by the test")
    monkeypatch.setattr(export, "sample_shape_keys", no_sampling)
    with pytest.raises(RuntimeError, match="forced by the test"):
        bpy.ops.facetensor.bake_for_export()
    assert bake_state(ft, obj) == baked

    monkeypatch.undo()
    assert bpy.ops.facetensor.bake_for_export() == {"FINISHED"}  # whole this time: it replaces the bake
    again = bake_state(ft, obj)
    assert again["assigned"] == baked["assigned"]  # the same name, not a .001
    assert list(again["actions"]) == list(baked["actions"])
    happiness = 'key_blocks["ft_happiness"].value'
    assert again["actions"][baked["assigned"][0]][happiness] != baked["actions"][baked["assigned"][0]][happiness]
    assert again["drivers"] == baked["drivers"]

    # the baked action deleted by hand: baking again still works, from the animation before the bake
    bpy.data.actions.remove(bpy.data.actions[baked["assigned"][0]])
    assert bpy.ops.facetensor.bake_for_export() == {"FINISHED"}
    assert bake_state(ft, obj)["actions"] == again["actions"]


def test_unbaking_gives_back_the_action_and_slot_and_a_damaged_record_is_no_crash(ft, tensor_file):
    """Remove Bake puts back the Key's own action and (Blender 4.4+) its slot; a bake record that lost
    one of its properties by hand still bakes again and unbakes, with no KeyError."""
    export = addon_module(ft, "blender.export")
    obj = animated_head(ft, tensor_file)
    keyed = obj.shape_key_add(name="artist_keyed", from_mix=False)  # the Key's own action
    for frame, value in ((1, 0.0), (21, 0.8)):
        keyed.value = value
        keyed.keyframe_insert("value", frame=frame)
    own = bake_state(ft, obj)["assigned"]
    assert own[0] is not None
    assert bpy.ops.facetensor.bake_for_export() == {"FINISHED"}
    assert bake_state(ft, obj)["assigned"] != own
    assert bpy.ops.facetensor.bake_for_export(remove=True) == {"FINISHED"}
    assert bake_state(ft, obj)["assigned"] == own
    assert not [k for k in obj.data.shape_keys.keys() if k.startswith("_facetensor")]

    assert bpy.ops.facetensor.bake_for_export() == {"FINISHED"}
    del obj.data.shape_keys[export.PREVIOUS_ACTION]  # a damaged record
    assert bpy.ops.facetensor.bake_for_export() == {"FINISHED"}
    assert bake_state(ft, obj)["assigned"][0].endswith("_shape_keys_baked")
    assert bpy.ops.facetensor.bake_for_export(remove=True) == {"FINISHED"}
    assert not [a for a in bpy.data.actions if "baked" in a.name]
