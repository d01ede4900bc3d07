"""Expression controls inside real Blender: shape key, bounded keyframable
property, Python-free driver; saved, reloaded with scripts disabled, moved."""
import hashlib
import os

import bpy
import numpy as np
import pytest

from .helpers import evaluated, snapshot, two_class_model

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FIXTURE = os.path.join(ROOT, "blend-fixtures", "artist_head.blend")


@pytest.fixture(scope="module")
def ict_smile_model(ft, ict_path, tmp_path_factory):
    """neutral -> happiness on the full ICT head: identities with and without a smile."""
    shapes = np.load(os.path.join(ict_path, "shapes.npz"), allow_pickle=False)
    names = list(shapes["expression_names"])
    ident = shapes["identity"][:12].astype(np.float64)
    neutral = ft.mesh.read_mesh(os.path.join(ict_path, "FaceXModel", "generic_neutral_mesh.obj")).vertices
    smile = sum(shapes["expression"][names.index(s)] - neutral for s in ("mouthSmile_L", "mouthSmile_R"))
    rng = np.random.default_rng(0)
    faces = np.concatenate([ident, ident + smile * rng.uniform(0.8, 1.0, (12, 1, 1))]).astype(np.float32)
    model = ft.two_class.fit_two_class(faces, ["neutral"] * 12 + ["happiness"] * 12,
                                       ("neutral", "happiness"), source="ICT test faces")
    path = str(tmp_path_factory.mktemp("models") / "happiness.npz")
    model.save(path)
    return model, path


def import_ict_head(ict_path):
    path = os.path.join(ict_path, "FaceXModel", "generic_neutral_mesh.obj")
    assert bpy.ops.facetensor.import_face(filepath=path, scale=0.01) == {"FINISHED"}
    return bpy.context.active_object


def test_import_face_keeps_vertices_faces_and_uvs(ft, empty_scene, ict_path):
    obj = import_ict_head(ict_path)
    mesh = ft.mesh.read_mesh(os.path.join(ict_path, "FaceXModel", "generic_neutral_mesh.obj"))
    assert len(obj.data.vertices) == 26719 and len(obj.data.polygons) == 26384
    np.testing.assert_allclose(ft.objects.base_coordinates(obj), mesh.vertices, atol=1e-5)
    uv = np.empty(len(obj.data.loops) * 2, np.float32)
    obj.data.uv_layers.active.data.foreach_get("uv", uv)
    np.testing.assert_allclose(uv.reshape(-1, 2), mesh.uvs, atol=1e-6)
    assert tuple(obj.scale) == pytest.approx((0.01, 0.01, 0.01))


def test_control_end_to_end(ft, empty_scene, ict_path, ict_smile_model, tmp_path):
    model, model_path = ict_smile_model
    obj = import_ict_head(ict_path)
    base = ft.objects.base_coordinates(obj).copy()
    assert bpy.ops.facetensor.add_expression_control(filepath=model_path) == {"FINISHED"}

    key = obj.data.shape_keys
    assert [b.name for b in key.key_blocks] == ["Basis", "ft_happiness"]
    lo, hi = model.control_range
    ui = obj.id_properties_ui("facetensor_happiness").as_dict()
    assert (ui["min"], ui["max"]) == pytest.approx((lo, hi))
    assert lo < 0 < 1 < hi
    (fc,) = key.animation_data.drivers
    assert fc.driver.type == "AVERAGE" and not fc.driver.use_self
    (var,) = fc.driver.variables
    assert var.type == "SINGLE_PROP" and var.targets[0].id == obj
    assert var.targets[0].data_path == '["facetensor_happiness"]'
    with open(model_path, "rb") as f:
        sha256 = hashlib.sha256(f.read()).hexdigest()
    record = obj["_facetensor_controls"].to_dict()
    assert record == {"format": "facetensor-controls", "format_version": 1, "controls": {"facetensor_happiness": {
        "family": "expression", "shape_key": "ft_happiness", "range": [lo, hi],
        "source": {"type": "model", "kind": "two_class_direction", "file": "happiness.npz", "sha256": sha256,
                   "learnt_from": "ICT test faces"}}}}

    # keyframe 0 -> 1 -> 0 like an artist would
    scene = bpy.context.scene
    for frame, value in [(1, 0.0), (11, 1.0), (21, 0.0)]:
        obj["facetensor_happiness"] = value
        obj.keyframe_insert('["facetensor_happiness"]', frame=frame)
    path = str(tmp_path / "smile.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)

    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False, use_scripts=False)
    assert not bpy.context.preferences.filepaths.use_scripts_auto_execute
    obj = bpy.data.objects["generic_neutral_mesh"]
    assert obj["_facetensor_controls"].to_dict() == record
    scene = bpy.context.scene
    for frame, value in [(1, 0.0), (6, 0.5), (11, 1.0)]:
        scene.frame_set(frame)
        assert obj["facetensor_happiness"] == pytest.approx(value, abs=1e-6)
        np.testing.assert_allclose(evaluated(ft.objects, obj), base + value * model.delta, atol=2e-5)
    # a direct change, without animation, moves it too (the keyframes are removed first)
    obj.animation_data_clear()
    obj["facetensor_happiness"] = 0.8
    obj.update_tag()
    np.testing.assert_allclose(evaluated(ft.objects, obj), base + 0.8 * model.delta, atol=2e-5)
    # the displacement is the model's: mean smile of the training set along its direction
    assert np.linalg.norm(model.delta, axis=1).max() > 0.5  # cm: a visible smile


def test_running_twice_duplicates_nothing(ft, empty_scene, ict_path, ict_smile_model):
    model, model_path = ict_smile_model
    obj = import_ict_head(ict_path)
    bpy.ops.facetensor.add_expression_control(filepath=model_path)
    obj["facetensor_happiness"] = 0.4
    first = snapshot()
    assert bpy.ops.facetensor.add_expression_control(filepath=model_path) == {"FINISHED"}
    assert snapshot() == first
    assert [k for k in obj.keys() if k.startswith("facetensor")] == ["facetensor_happiness"]
    assert len(obj.data.shape_keys.animation_data.drivers) == 1


def test_shape_keys_written_with_foreach_set_from_float32(ft, empty_scene, ict_path, ict_smile_model):
    model, _ = ict_smile_model
    obj = import_ict_head(ict_path)
    c = ft.controls.add_expression_control(obj, model, name="smile_a")
    block = obj.data.shape_keys.key_blocks[c.shape_key_name]
    co = np.empty(len(block.data) * 3, np.float32)
    block.data.foreach_get("co", co)
    np.testing.assert_allclose(co.reshape(-1, 3), ft.objects.base_coordinates(obj) + model.delta, atol=1e-5)


def fixture_head():
    bpy.ops.wm.open_mainfile(filepath=FIXTURE, load_ui=False)
    obj = bpy.data.objects["ArtistHead"]
    bpy.context.view_layer.objects.active = obj
    return obj


def test_artist_work_survives(ft, tmp_path):
    obj = fixture_head()
    before = snapshot()
    model = two_class_model(ft.two_class, ft.objects.base_coordinates(obj), np.random.default_rng(1))
    c = ft.controls.add_expression_control(obj, model)
    after = snapshot()
    # everything the artist had is still there, unchanged
    assert after["object:ArtistHead"]["blocks"][:3] == before["object:ArtistHead"]["blocks"]
    assert set(before["object:ArtistHead"]["key_drivers"]) < set(after["object:ArtistHead"]["key_drivers"])
    for k in ("artist_brow", "artist_notes", "facetensor_surprise"):
        assert after["object:ArtistHead"]["props"][k] == before["object:ArtistHead"]["props"][k]
        assert after["object:ArtistHead"].get("ui_" + k) == before["object:ArtistHead"].get("ui_" + k)
    for f in (1, 10, 20):
        assert after[f"frame{f}"]["ArtistHead"]["artist_brow"] == before[f"frame{f}"]["ArtistHead"]["artist_brow"]
    assert obj.data.shape_keys.key_blocks["artist_jaw"].value == pytest.approx(0.25)
    # the artist's driver still drives, and ours too, together
    bpy.context.scene.frame_set(20)
    obj[c.property_name] = 1.0
    obj.update_tag()
    rest = ft.objects.base_coordinates(obj)
    key = obj.data.shape_keys
    expected = rest.astype(np.float64)
    for name, weight in [("artist_brow_up", 0.5), ("artist_jaw", 0.25), (c.shape_key_name, 1.0)]:
        co = np.empty(len(rest) * 3, np.float32)
        key.key_blocks[name].data.foreach_get("co", co)
        expected += weight * (co.reshape(-1, 3) - rest)
    np.testing.assert_allclose(evaluated(ft.objects, obj), expected, atol=1e-4)


def test_name_clash_with_artist_property_is_refused_unless_replace(ft):
    obj = fixture_head()
    model = two_class_model(ft.two_class, ft.objects.base_coordinates(obj), np.random.default_rng(2))
    before = snapshot()
    with pytest.raises(ValueError, match="did not make"):
        ft.controls.add_expression_control(obj, model, name="surprise")
    assert snapshot() == before
    ft.controls.add_expression_control(obj, model, name="surprise", replace=True)
    assert ft.controls.is_facetensor_property(obj, "facetensor_surprise")
    assert "ft_surprise" in obj.data.shape_keys.key_blocks


def test_remove_control_leaves_artist_work(ft):
    obj = fixture_head()
    before = snapshot()
    model = two_class_model(ft.two_class, ft.objects.base_coordinates(obj), np.random.default_rng(3))
    ft.controls.add_expression_control(obj, model)
    assert ft.controls.control_records(obj)["facetensor_happiness"].family == "expression"
    ft.controls.remove_expression_control(obj, "happiness")
    assert snapshot() == before
    assert "_facetensor_controls" not in obj.keys()
    with pytest.raises(ValueError, match="no facetensor control"):
        ft.controls.remove_expression_control(obj, "surprise")  # the artist's own, not ours
