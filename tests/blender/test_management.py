"""Managing the controls on a head: Reset All, Key All, Remove (one, a family), each one
undo step; controls whose key or property was deleted come back working; a control
from another model of the same name needs Replace."""
import bpy
import numpy as np
import pytest

from .helpers import addon_module, asm_model, driver_report, evaluated, tensor_model, two_class_model
from .test_controls import fixture_head
from .test_tensor_controls import artist_head_without_lookalike, key_co


@pytest.fixture(scope="module")
def files(ft, tmp_path_factory):
    base = ft.objects.base_coordinates(fixture_head()).copy()
    folder = tmp_path_factory.mktemp("management")
    paths = {"tensor": str(folder / "tensor.npz"), "asm": str(folder / "asm.npz"),
             "smile": str(folder / "smile.npz"), "other_smile": str(folder / "other_smile.npz")}
    tensor_model(addon_module(ft, "model.tensor"), base, np.random.default_rng(30)).save(paths["tensor"])
    asm_model(addon_module(ft, "model.asm"), base, np.random.default_rng(31)).save(paths["asm"])
    two_class_model(ft.two_class, base, np.random.default_rng(32)).save(paths["smile"])
    two_class_model(ft.two_class, base, np.random.default_rng(33)).save(paths["other_smile"])
    return paths


def head_with_controls(files):
    obj = artist_head_without_lookalike()
    assert bpy.ops.facetensor.add_model_controls(filepath=files["tensor"], transitions="anger:fear") == {"FINISHED"}
    assert bpy.ops.facetensor.add_model_controls(filepath=files["asm"], asm_modes=2) == {"FINISHED"}
    return obj


def test_the_operators_are_each_one_undo_step(ft):
    ops = addon_module(ft, "blender.controls_operators")
    for cls in (ops.FACETENSOR_OT_reset_controls, ops.FACETENSOR_OT_key_controls, ops.FACETENSOR_OT_remove_controls,
                addon_module(ft, "blender.export_operators").FACETENSOR_OT_bake_for_export):
        assert cls.bl_options == {"REGISTER", "UNDO"}


def test_reset_all_and_key_all(ft, files):
    obj = head_with_controls(files)
    props = ft.controls.controls_of(obj)
    assert len(props) == 9
    for i, p in enumerate(props):
        obj[p] = 0.1 * (i + 1)
    bpy.context.scene.frame_set(5)
    obj["artist_brow"] = 0.7  # not ours: left alone
    assert bpy.ops.facetensor.key_controls() == {"FINISHED"}
    assert bpy.ops.facetensor.reset_controls(family="asm_mode") == {"FINISHED"}
    assert [obj[p] for p in props[-2:]] == [0.0, 0.0] and obj[props[0]] == pytest.approx(0.1)
    assert bpy.ops.facetensor.reset_controls() == {"FINISHED"}
    assert all(obj[p] == 0.0 for p in props) and obj["artist_brow"] == pytest.approx(0.7)
    obj["artist_brow"] = 0.0
    obj.update_tag()
    artist_only = evaluated(ft.objects, obj)
    np.testing.assert_allclose(artist_only, ft.objects.base_coordinates(obj) + 0.25 * (
        key_co(obj, "artist_jaw") - ft.objects.base_coordinates(obj)), atol=1e-5)  # every control at rest
    bpy.context.scene.frame_set(1)
    bpy.context.scene.frame_set(5)  # the keys bring the values back
    assert [obj[p] for p in props] == pytest.approx([0.1 * (i + 1) for i in range(9)])
    with pytest.raises(RuntimeError, match="control family 'nonsense' is not one of"):
        bpy.ops.facetensor.reset_controls(family="nonsense")


def test_remove_one_control_and_a_family(ft, files):
    obj = head_with_controls(files)
    obj["facetensor_anger"] = 0.5
    obj.keyframe_insert('["facetensor_anger"]', frame=1)
    assert bpy.ops.facetensor.remove_controls(control="facetensor_anger") == {"FINISHED"}
    assert "facetensor_anger" not in obj.keys() and "ft_anger" not in obj.data.shape_keys.key_blocks
    objects = addon_module(ft, "blender.objects")
    assert not [fc for fc in objects.fcurves_of(obj.animation_data.action) if "facetensor_anger" in fc.data_path]
    assert "facetensor_anger" not in obj["_facetensor_controls"]["controls"]
    assert bpy.ops.facetensor.remove_controls(family="expression") == {"FINISHED"}
    groups = ft.controls.controls_by_group(obj)
    assert groups["expression"] == [] and groups["transition"] == ["facetensor_anger_to_fear"]
    assert len(groups["asm_mode"]) == 2
    assert "artist_brow_up" in obj.data.shape_keys.key_blocks  # the artist's keys stay
    with pytest.raises(RuntimeError, match="has no facetensor control 'facetensor_nonsense'"):
        bpy.ops.facetensor.remove_controls(control="facetensor_nonsense")


def delete_shape_key_in_the_panel(obj, name):
    """What the Shape Keys panel's minus button runs: ``object.shape_key_remove`` on the active key.

    Not ``Object.shape_key_remove`` from a script on its own: in Blender 4.x/5.0 that frees the
    key's drivers without a depsgraph rebuild, and bpy 5.0.1 segfaults at the next evaluation,
    facetensor or not (``controls.remove_shape_key`` is the script's safe way)."""
    obj.active_shape_key_index = obj.data.shape_keys.key_blocks.find(name)
    assert bpy.ops.object.shape_key_remove() == {"FINISHED"}


@pytest.mark.parametrize("deleted", ["property", "shape key", "shape key from a script", "both"])
def test_a_deleted_control_comes_back_working(ft, files, deleted):
    obj = head_with_controls(files)
    rest = ft.objects.base_coordinates(obj).astype(np.float64)
    (happiness,) = ft.controls.tensor_control_specs(addon_module(ft, "model.tensor").TensorModel.load(files["tensor"]),
                                                    ["happiness"])
    evaluated(ft.objects, obj)  # the depsgraph holds the driver before it is broken
    if deleted in ("property", "both"):
        del obj["facetensor_happiness"]
    if deleted in ("shape key", "both"):
        delete_shape_key_in_the_panel(obj, "ft_happiness")
    if deleted == "shape key from a script":
        ft.controls.remove_shape_key(obj, obj.data.shape_keys.key_blocks["ft_happiness"])
    obj.update_tag()
    evaluated(ft.objects, obj)  # a driver left without its target is evaluated once and flagged invalid
    assert bpy.ops.facetensor.add_model_controls(filepath=files["tensor"], transitions="anger:fear") == {"FINISHED"}
    drivers = [d for d in driver_report(obj.data.shape_keys) if d[0] == 'key_blocks["ft_happiness"].value']
    assert len(drivers) == 1 and drivers[0][4]  # one driver, valid
    obj["facetensor_happiness"] = 1.0
    obj.update_tag()
    got = evaluated(ft.objects, obj) - rest
    brow = 0.5 * obj["artist_brow"] * (key_co(obj, "artist_brow_up") - rest) \
        + 0.25 * (key_co(obj, "artist_jaw") - rest)
    np.testing.assert_allclose(got - brow, happiness.delta, atol=1e-4)


def test_a_control_from_another_model_needs_replace(ft, files):
    obj = artist_head_without_lookalike()
    assert bpy.ops.facetensor.add_model_controls(filepath=files["smile"]) == {"FINISHED"}
    assert bpy.ops.facetensor.add_model_controls(filepath=files["smile"]) == {"FINISHED"}  # the same: in place
    with pytest.raises(RuntimeError, match=r"'facetensor_happiness' \(from smile.npz, sha256 [0-9a-f]{12}\) "
                                           r"made from another model than other_smile.npz"):
        bpy.ops.facetensor.add_model_controls(filepath=files["other_smile"])
    record = obj["_facetensor_controls"]["controls"]["facetensor_happiness"]["source"]
    assert record["file"] == "smile.npz"
    assert bpy.ops.facetensor.add_model_controls(filepath=files["other_smile"], replace=True) == {"FINISHED"}
    assert obj["_facetensor_controls"]["controls"]["facetensor_happiness"]["source"]["file"] == "other_smile.npz"


def test_the_panel_says_what_is_selected_when_it_is_not_a_mesh(ft, empty_scene):
    from .helpers import draw_panel
    panels = addon_module(ft, "blender.controls_panels")
    assert ("label", "Select a head (a mesh)") in draw_panel(panels.FACETENSOR_PT_controls, bpy.context)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    bpy.context.scene.collection.objects.link(cam)
    bpy.context.view_layer.objects.active = cam
    log = draw_panel(panels.FACETENSOR_PT_controls, bpy.context)
    assert ("label", "Camera is a camera, not a mesh") in log
    assert ("operator", "facetensor.add_model_controls") not in log



def _drive_from(block, path: str, obj, prop: str):
    """An artist's own Python-free driver on a shape key's ``path``, from one of their properties."""
    fc = block.driver_add(path)
    fc.driver.type = "AVERAGE"
    var = fc.driver.variables.new()
    var.targets[0].id = obj
    var.targets[0].data_path = f'["{prop}"]'


def test_a_driven_key_removed_by_facetensor_leaves_blender_evaluating(ft, files):
    """``remove_shape_key`` takes every driver of the key out through ``driver_remove`` first. With
    ``Object.shape_key_remove`` alone, bpy 5.0.1 segfaulted here (3 runs of 3): it frees the drivers
    and the depsgraph, not rebuilt, evaluates them."""
    obj = artist_head_without_lookalike()
    key = obj.data.shape_keys
    for i in range(12):
        obj[f"artist_{i}"] = 0.5
        block = obj.shape_key_add(name=f"driven_{i}", from_mix=False)
        _drive_from(block, "value", obj, f"artist_{i}")
        _drive_from(block, "mute", obj, "artist_brow")
    for i in range(0, 12, 2):
        evaluated(ft.objects, obj)  # the depsgraph holds every driver
        ft.controls.remove_shape_key(obj, key.key_blocks[f"driven_{i}"])
        obj[f"artist_{i + 1}"] = 1.0
        obj.update_tag()
        evaluated(ft.objects, obj)
    paths = {d[0] for d in driver_report(key)}
    assert not [p for p in paths if any(f'"driven_{i}"' in p for i in range(0, 12, 2))]  # none left dead
    assert {f'key_blocks["driven_{i}"].{p}' for i in range(1, 12, 2) for p in ("value", "mute")} <= paths
    assert all(d[4] for d in driver_report(key))
    assert [b.name for b in key.key_blocks][-6:] == [f"driven_{i}" for i in range(1, 12, 2)]


def test_removing_controls_whose_keys_carry_more_drivers(ft, files):
    """The artist drove the mute of each expression key: *Remove* takes those drivers with the
    key (Blender 3.4 would keep them, pointing at nothing), and Blender keeps evaluating."""
    obj = head_with_controls(files)
    key = obj.data.shape_keys
    expressions = ft.controls.controls_by_group(obj)["expression"]
    records = ft.controls.control_records(obj)
    assert len(expressions) == 6
    obj["artist_mute"] = 0.0
    for prop in expressions:
        _drive_from(key.key_blocks[records[prop].shape_key], "mute", obj, "artist_mute")
    evaluated(ft.objects, obj)
    assert bpy.ops.facetensor.remove_controls(family="expression") == {"FINISHED"}
    for _ in range(3):
        obj["artist_mute"] = 1.0 - obj["artist_mute"]
        obj.update_tag()
        evaluated(ft.objects, obj)
    paths = [d[0] for d in driver_report(key)]
    assert not [p for p in paths if any(f'"{records[prop].shape_key}"' in p for prop in expressions)]
    assert 'key_blocks["ft_anger_to_fear"].value' in paths and all(d[4] for d in driver_report(key))
