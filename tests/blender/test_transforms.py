"""Import axes and object transforms: the controls move the head the same in the world
whatever axes it was imported with and whether its rotation and scale are applied."""
import math
import os

import bpy
import numpy as np
import pytest
from mathutils import Euler

from .helpers import evaluated
from .test_controls import ict_smile_model  # noqa: F401  (a fixture)

HEAD = ("FaceXModel", "generic_neutral_mesh.obj")


def world(obj, local):
    m = np.array(obj.matrix_world, np.float64)
    return np.asarray(local, np.float64) @ m[:3, :3].T + m[:3, 3]


def import_head(ict_path, **axes):
    assert bpy.ops.facetensor.import_face(filepath=os.path.join(ict_path, *HEAD), scale=0.01, **axes) == {"FINISHED"}
    bpy.context.view_layer.update()
    return bpy.context.active_object


def test_the_default_import_stands_the_head_up_facing_minus_y(ft, empty_scene, ict_path):
    obj = import_head(ict_path)
    local = ft.objects.base_coordinates(obj).astype(np.float64)
    w = world(obj, local)
    extent = w.max(0) - w.min(0)
    assert extent[2] == pytest.approx((local[:, 1].max() - local[:, 1].min()) * 0.01, rel=1e-5)  # ICT's +Y is up
    nose = int(np.argmax(local[:, 2]))  # ICT looks along +Z: the nose tip is the largest z
    assert w[nose, 1] == pytest.approx(w[:, 1].min())  # in Blender it looks to -Y
    assert tuple(obj.scale) == pytest.approx((0.01,) * 3)
    np.testing.assert_allclose(local, ft.mesh.read_mesh(os.path.join(ict_path, *HEAD)).vertices, atol=1e-5)


def test_axes_that_match_are_refused(ft, empty_scene, ict_path):
    with pytest.raises(RuntimeError, match="must differ"):
        bpy.ops.facetensor.import_face(filepath=os.path.join(ict_path, *HEAD), forward_axis="Y", up_axis="-Y")
    assert len(bpy.data.objects) == 0


def world_displacement(ft, obj, model_path):
    assert bpy.ops.facetensor.add_expression_control(filepath=model_path) == {"FINISHED"}
    rest = world(obj, evaluated(ft.objects, obj))
    obj["facetensor_happiness"] = 1.0
    obj.update_tag()
    bpy.context.view_layer.update()
    return world(obj, evaluated(ft.objects, obj)) - rest


def test_a_control_moves_the_head_the_same_with_its_transform_applied_or_not(
        ft, empty_scene, ict_path, ict_smile_model):  # noqa: F811
    model, path = ict_smile_model
    plain = world_displacement(ft, import_head(ict_path), path)  # rotated and scaled by the import
    assert np.linalg.norm(plain, axis=1).max() > 0.004  # metres: a visible smile

    bpy.ops.wm.read_homefile(use_empty=True)
    obj = import_head(ict_path)
    bpy.ops.object.transform_apply(location=False, rotation=True, scale=True)  # rigging hygiene
    assert tuple(obj.scale) == pytest.approx((1, 1, 1))
    np.testing.assert_allclose(world_displacement(ft, obj, path), plain, atol=1e-6)

    bpy.ops.wm.read_homefile(use_empty=True)
    obj = import_head(ict_path, forward_axis="Y", up_axis="Z")  # other axes, then turned by hand
    turn = Euler((math.radians(30), 0, math.radians(-20))).to_matrix().to_4x4()
    obj.matrix_world = turn @ obj.matrix_world
    bpy.context.view_layer.update()
    bpy.ops.object.transform_apply(location=False, rotation=True, scale=True)
    # the same smile, turned with the head: turn . (Y, Z import) . (default import)^-1. Not an
    # axis-aligned turn, so the head's rotation is fitted: the model's mean face is not this
    # person's, which leaves a fraction of a degree (0.2% of the smile here)
    change = np.array(turn)[:3, :3] @ import_matrix("Y", "Z") @ np.linalg.inv(import_matrix("-Z", "Y"))
    error = np.linalg.norm(world_displacement(ft, obj, path) - plain @ change.T, axis=1)
    assert error.max() < 0.01 * np.linalg.norm(plain, axis=1).max()


def import_matrix(forward, up):
    from bpy_extras.io_utils import axis_conversion
    return np.array(axis_conversion(from_forward=forward, from_up=up).to_3x3(), np.float64)


def test_a_reordered_head_is_still_refused(ft, empty_scene, ict_path, ict_smile_model):  # noqa: F811
    _, path = ict_smile_model
    obj = import_head(ict_path)
    co = ft.objects.base_coordinates(obj)
    obj.data.vertices.foreach_set("co", np.roll(co, 1000, axis=0).ravel())
    with pytest.raises(RuntimeError, match="not its vertex order"):
        bpy.ops.facetensor.add_expression_control(filepath=path)


def test_applying_the_transform_after_adding_controls_keeps_them(ft, empty_scene, ict_path, ict_smile_model):  # noqa: F811
    """Apply All Transforms before export (docs/export.md): the keys are transformed with the mesh."""
    _, path = ict_smile_model
    obj = import_head(ict_path)
    plain = world_displacement(ft, obj, path)
    bpy.ops.object.transform_apply(location=False, rotation=True, scale=True)
    bpy.context.view_layer.update()
    assert tuple(obj.scale) == pytest.approx((1, 1, 1)) and tuple(obj.rotation_euler) == pytest.approx((0, 0, 0))
    obj["facetensor_happiness"] = 0.0
    obj.update_tag()
    rest = world(obj, evaluated(ft.objects, obj))
    obj["facetensor_happiness"] = 1.0
    obj.update_tag()
    np.testing.assert_allclose(world(obj, evaluated(ft.objects, obj)) - rest, plain, atol=1e-6)
