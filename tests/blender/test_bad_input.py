"""Bad input in Blender: a clear error, and the scene exactly as it was."""

import bpy
import numpy as np
import pytest

from .helpers import snapshot, two_class_model
from .test_controls import fixture_head


@pytest.fixture
def head_and_model(ft, tmp_path):
    obj = fixture_head()
    model = two_class_model(ft.two_class, ft.objects.base_coordinates(obj), np.random.default_rng(5))
    path = str(tmp_path / "model.npz")
    model.save(path)
    return obj, model, path


def run_operator_expecting_error(message, **kwargs):
    before = snapshot()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.facetensor.add_expression_control(**kwargs)
    assert snapshot() == before


def test_vertex_count_mismatch(ft, head_and_model):
    _, _, path = head_and_model
    bpy.ops.mesh.primitive_cube_add()
    run_operator_expecting_error("has 8 vertices; the model .* was made for 162", filepath=path)


def test_reordered_vertices(ft, head_and_model, tmp_path):
    obj, model, _ = head_and_model
    perm = np.random.default_rng(0).permutation(model.vertex_count)
    shuffled = ft.two_class.TwoClassModel(**{**model.__dict__, "mean": model.mean[perm],
                                             "direction": model.direction[perm]})
    path = str(tmp_path / "shuffled.npz")
    shuffled.save(path)
    run_operator_expecting_error("not its vertex order", filepath=path)


def test_missing_and_corrupt_model_files(ft, head_and_model, tmp_path):
    run_operator_expecting_error("no such model file", filepath=str(tmp_path / "nope.npz"))
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"\x00" * 100)
    run_operator_expecting_error("bad.npz: not a readable", filepath=str(bad))


def test_nan_in_model(ft, head_and_model, tmp_path):
    _, model, path = head_and_model
    fields = dict(np.load(path, allow_pickle=False))
    fields["direction"] = fields["direction"].copy()
    fields["direction"][4, 1] = np.nan
    nan_path = str(tmp_path / "nan.npz")
    np.savez(nan_path, **fields)
    run_operator_expecting_error("'direction' has NaN", filepath=nan_path)


def test_not_a_mesh(ft, head_and_model):
    _, model, _ = head_and_model
    bpy.ops.object.empty_add()
    before = snapshot()
    with pytest.raises(ValueError, match="need a mesh object"):
        ft.controls.add_expression_control(bpy.context.active_object, model)
    assert snapshot() == before


def test_failure_half_way_rolls_back(ft, head_and_model, monkeypatch):
    obj, model, _ = head_and_model
    bpy.ops.object.select_all(action="DESELECT")
    obj.shape_key_clear()  # a face without shape keys: Basis would be added too
    before = snapshot()

    def broken(*args, **kwargs):
        raise RuntimeError("simulated failure while adding the driver")

    monkeypatch.setattr(type(obj.data.shape_keys.key_blocks[0]) if obj.data.shape_keys else bpy.types.ShapeKey,
                        "driver_add", broken, raising=False)
    with pytest.raises(RuntimeError, match="simulated failure"):
        ft.controls.add_expression_control(obj, model)
    assert snapshot() == before
    assert obj.data.shape_keys is None


def test_bad_obj_import_changes_nothing(ft, tmp_path):
    bpy.ops.wm.read_homefile(use_empty=True)
    bad = tmp_path / "broken.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 zz\nf 1 2 3\n")
    before = snapshot()
    with pytest.raises(RuntimeError, match="broken.obj: line 3 is not a vertex"):
        bpy.ops.facetensor.import_face(filepath=str(bad))
    assert snapshot() == before
    with pytest.raises(RuntimeError, match="no such file"):
        bpy.ops.facetensor.import_face(filepath=str(tmp_path / "missing.obj"))
    assert snapshot() == before
