"""Face from Photo in Blender: a synthetic fit (ICT's neutral face, a known camera) and the real fit
of a real photo (takeo, through the operator) become a textured mesh, a matched camera with the photo
behind it, and controls; a bad photo leaves the scene as it was."""
import importlib
import os

import bpy
import numpy as np
import pytest

from ..data_paths import shared_data
from .helpers import snapshot

W, H = 320, 360


@pytest.fixture(scope="module")
def mods(ft):
    class M:
        photo = importlib.import_module(f"{ft.name}.blender.photo")
        ict = importlib.import_module(f"{ft.name}.data.ict")
        native = importlib.import_module(f"{ft.name}._native")
        io_landmarks = importlib.import_module(f"{ft.name}.io.landmarks")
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
    camera = mods.native.reconstruct.Camera(np.diag([1.0, -1.0, -1.0]) @ yaw, 9.0, [W / 2 + 7, H / 2 - 20])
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
    want = camera.s * (np.asarray(camera.R) @ vertices[4275])[:2] + np.asarray(camera.t)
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


PHOTOS = str(shared_data() / "photos")


@pytest.fixture(scope="module")
def smile_frown_model(ft, ict_path, tmp_path_factory):
    """frowning -> smiling on the full ICT head (the paper's figure 10 control)."""
    shapes = np.load(os.path.join(ict_path, "shapes.npz"), allow_pickle=False)
    names = list(shapes["expression_names"])
    ident = shapes["identity"][:8].astype(np.float64)
    neutral = ft.mesh.read_mesh(os.path.join(ict_path, "FaceXModel", "generic_neutral_mesh.obj")).vertices
    delta = lambda keys: sum(shapes["expression"][names.index(k)] - neutral for k in keys)  # noqa: E731
    smile, frown = delta(("mouthSmile_L", "mouthSmile_R")), delta(("mouthFrown_L", "mouthFrown_R"))
    faces = np.concatenate([ident + frown, ident + smile]).astype(np.float32)
    model = ft.two_class.fit_two_class(faces, ["frowning"] * 8 + ["smiling"] * 8, ("frowning", "smiling"),
                                       source="ICT test faces")
    path = str(tmp_path_factory.mktemp("models") / "smile.npz")
    model.save(path)
    return path


def test_operator_reconstructs_a_real_photo(mods, ict_path, smile_frown_model, empty_scene, monkeypatch):
    """takeo.ppm + its landmarks: the real fit (reconstruct_photo), a textured mesh, a camera
    that puts the fitted landmarks on the photo's, the photo behind it, and controls, in one step."""
    from bpy_extras.object_utils import world_to_camera_view
    photo, landmarks = os.path.join(PHOTOS, "takeo.ppm"), os.path.join(PHOTOS, "takeo.pts")
    monkeypatch.setenv("FACETENSOR_ICT", ict_path)
    assert bpy.ops.facetensor.face_from_photo(filepath=photo, landmarks_path=landmarks,
                                              model_path=smile_frown_model, texture_size=128) == {"FINISHED"}
    face = bpy.context.view_layer.objects.active
    assert len(face.data.vertices) == 26719
    tex = [n for n in face.data.materials[0].node_tree.nodes if n.type == "TEX_IMAGE"]
    assert tex and tex[0].image.size[:] == (128, 128)
    scene = bpy.context.scene
    cam = scene.camera
    assert cam.data.type == "ORTHO" and cam.data.background_images[0].image.filepath == photo
    assert (scene.render.resolution_x, scene.render.resolution_y) == (150, 225)
    # the fitted face seen through the Blender camera lands on the photo's landmarks
    ict_landmarks = mods.ict.load_ict(ict_path).landmarks68
    pts = mods.io_landmarks.read_image_landmarks(landmarks)
    errors = []
    for i in (30, 36, 45, 48, 54, 8):  # nose tip, eye corners, mouth corners, chin
        v = world_to_camera_view(scene, cam, face.matrix_world @ face.data.vertices[int(ict_landmarks[i])].co)
        errors.append(np.hypot(v.x * 150 - pts[i, 0], (1 - v.y) * 225 - pts[i, 1]))
    assert max(errors) < 8.0 and np.mean(errors) < 4.0, errors
    assert face["facetensor_photo_reprojection_px"] < 3.0
    # controls from the model file, on the reconstructed face
    assert [k.name for k in face.data.shape_keys.key_blocks] == ["Basis", "ft_frowning_to_smiling"]
    assert "facetensor_frowning_to_smiling" in face.keys() and "_facetensor_controls" in face.keys()


def test_operator_fits_the_51_inner_points_when_told(mods, ict_path, empty_scene, monkeypatch, tmp_path):
    """takeo's 68 points without the jaw, named ibug51: fitted as the 68 with the jaw missing; the
    same file named ibug68 is refused, naming it, and nothing is made."""
    pts = mods.io_landmarks.read_image_landmarks(os.path.join(PHOTOS, "takeo.pts"))[17:]
    inner = tmp_path / "takeo51.csv"
    inner.write_text("\n".join(f"{x:.4f},{y:.4f}" for x, y in pts) + "\n")
    monkeypatch.setenv("FACETENSOR_ICT", ict_path)
    photo = os.path.join(PHOTOS, "takeo.ppm")
    before = snapshot()
    with pytest.raises(RuntimeError, match="takeo51.csv"):
        bpy.ops.facetensor.face_from_photo(filepath=photo, landmarks_path=str(inner), landmark_set="ibug68",
                                           texture_size=64)
    assert snapshot() == before
    assert bpy.ops.facetensor.face_from_photo(filepath=photo, landmarks_path=str(inner), landmark_set="ibug51",
                                              texture_size=64) == {"FINISHED"}
    face = bpy.context.view_layer.objects.active
    assert len(face.data.vertices) == 26719 and face["facetensor_photo_reprojection_px"] < 3.0


def test_operator_with_a_bad_photo_and_real_landmarks_changes_nothing(mods, fit, empty_scene):
    _, _, _, folder, _ = fit
    bad = folder / "broken.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    before = snapshot()
    counts = (len(bpy.data.images), len(bpy.data.materials), len(bpy.data.cameras), len(bpy.data.meshes))
    with pytest.raises(RuntimeError, match="broken.png"):
        bpy.ops.facetensor.face_from_photo(filepath=str(bad), landmarks_path=os.path.join(PHOTOS, "takeo.pts"))
    assert snapshot() == before
    assert (len(bpy.data.images), len(bpy.data.materials), len(bpy.data.cameras), len(bpy.data.meshes)) == counts
