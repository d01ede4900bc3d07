"""Face from Photo in Blender: a synthetic fit (ICT's neutral face, a known camera) becomes a
textured mesh, a matched camera with the photo behind it, and controls; a bad photo leaves the
scene as it was."""
import importlib

import bpy
import numpy as np
import pytest

from .helpers import snapshot

W, H = 320, 360


@pytest.fixture(scope="module")
def mods(ft):
    class M:
        photo = importlib.import_module(f"{ft.name}.blender.photo")
        ict = importlib.import_module(f"{ft.name}.data.ict")
        native = importlib.import_module(f"{ft.name}._native")
    return M


@pytest.fixture(scope="module")
def fit(mods, ict_path, tmp_path_factory):
    model = mods.ict.load_ict(ict_path)
    folder = tmp_path_factory.mktemp("photo")
    y, x = np.mgrid[0:H, 0:W]
    photo = np.stack([120 + 80 * np.sin(x / 30), 110 + 60 * np.cos(y / 40), 90 + 0 * x], -1).astype(np.uint8)
    path = folder / "face.png"
    mods.native.reconstruct.write_png(str(path), photo)
    a = np.radians(20)  # turned, so that rows and columns of the camera's matrix differ
    yaw = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    camera = {"s": 9.0, "R": np.diag([1.0, -1.0, -1.0]) @ yaw, "t": [W / 2 + 7, H / 2 - 20]}
    return model.neutral.vertices[: mods.ict.FACE_AREA], camera, str(path), folder, ict_path


def test_builds_mesh_material_and_camera(mods, fit, empty_scene):
    vertices, camera, path, _, ict = fit
    face, cam, report = mods.photo.build_face_from_photo(bpy.context, path, vertices=vertices, camera=camera,
                                                         size=128, ict_path=ict)
    assert len(face.data.vertices) == len(vertices)
    assert [m.name for m in face.data.materials][0].endswith("_face")
    tex = [n for n in face.data.materials[0].node_tree.nodes if n.type == "TEX_IMAGE"]
    assert tex and tex[0].image.size[:] == (128, 128) and tex[0].image.packed_file is not None
    index = np.zeros(len(face.data.polygons), np.int32)
    face.data.polygons.foreach_get("material_index", index)
    assert (index == 0).sum() > 0.8 * len(index)
    assert cam.type == "CAMERA" and cam.data.type == "ORTHO" and bpy.context.scene.camera == cam
    assert cam.data.show_background_images and cam.data.background_images[0].image.filepath
    assert (bpy.context.scene.render.resolution_x, bpy.context.scene.render.resolution_y) == (W, H)
    # the camera sees the face where the fit put it: the nose tip (vertex 0 region) projects to
    # the fit's pixel; Blender's view frame: ortho_scale spans the larger side
    nose = face.matrix_world @ face.data.vertices[4275].co  # iBUG 30, ICT's nose tip
    local = cam.matrix_world.inverted() @ nose
    px = W / 2 + local.x / cam.data.ortho_scale * max(W, H)
    py = H / 2 - local.y / cam.data.ortho_scale * max(W, H)
    want = camera["s"] * (np.asarray(camera["R"]) @ vertices[4275])[:2] + camera["t"]
    assert abs(px - want[0]) < 0.5 and abs(py - want[1]) < 0.5 and local.z < 0
    assert report["observed"] > 0 and report["lighting"]["r2"] > 0


def test_bad_photo_leaves_the_scene_unchanged(mods, fit, empty_scene):
    vertices, camera, _, folder, ict = fit
    bad = folder / "bad.jpg"
    bad.write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    before = snapshot()
    images, materials, cameras = len(bpy.data.images), len(bpy.data.materials), len(bpy.data.cameras)
    with pytest.raises(ValueError, match="bad.jpg"):
        mods.photo.build_face_from_photo(bpy.context, str(bad), vertices=vertices, camera=camera, size=64, ict_path=ict)
    with pytest.raises(RuntimeError, match="bad.jpg"):  # the operator's error report
        bpy.ops.facetensor.face_from_photo(filepath=str(bad))
    assert snapshot() == before
    assert (len(bpy.data.images), len(bpy.data.materials), len(bpy.data.cameras)) == (images, materials, cameras)


def test_a_failing_later_step_removes_what_was_made(mods, fit, empty_scene):
    vertices, camera, path, folder, ict = fit
    before = snapshot()
    counts = (len(bpy.data.images), len(bpy.data.materials), len(bpy.data.cameras))
    with pytest.raises(OSError):
        mods.photo.build_face_from_photo(bpy.context, path, vertices=vertices, camera=camera, size=64, ict_path=ict,
                                         model_path=str(folder / "no_such_model.npz"))
    assert snapshot() == before
    assert (len(bpy.data.images), len(bpy.data.materials), len(bpy.data.cameras)) == counts
