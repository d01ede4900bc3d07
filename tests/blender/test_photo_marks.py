"""Landmarks placed by hand on the photo in Blender (issue 12's primary path): the photo as an image
empty with the 68 iBUG markers on it, their pixels exact, and Face from Photo from them; a moved
marker moves its point, a deleted one is a missing point, too few fail with the scene unchanged."""
import importlib
import os
from types import SimpleNamespace

import bpy
import numpy as np
import pytest
from mathutils import Matrix, Vector

from ..data_paths import shared_data
from .helpers import draw_panel, snapshot

PHOTOS = str(shared_data() / "photos")
EINSTEIN, EINSTEIN_PTS = os.path.join(PHOTOS, "einstein.jpg"), os.path.join(PHOTOS, "einstein.pts")
TAKEO, TAKEO_PTS = os.path.join(PHOTOS, "takeo.ppm"), os.path.join(PHOTOS, "takeo.pts")


@pytest.fixture(scope="module")
def mods(ft):
    class M:
        marks = importlib.import_module(f"{ft.name}.blender.photo_marks")
        plane = importlib.import_module(f"{ft.name}.reconstruct.marks")
        pipeline = importlib.import_module(f"{ft.name}.reconstruct.pipeline")
        io_landmarks = importlib.import_module(f"{ft.name}.io.landmarks")
        panels = importlib.import_module(f"{ft.name}.blender.photo_panels")
    return M


@pytest.fixture
def ict_env(ict_path, monkeypatch):
    monkeypatch.setenv("FACETENSOR_ICT", ict_path)
    return ict_path


def place(photo, start="MEAN_FACE"):
    """The operator, as the artist runs it; the new image empty is the active object."""
    assert bpy.ops.facetensor.add_photo_marks(filepath=photo, start=start) == {"FINISHED"}
    board = bpy.context.view_layer.objects.active
    assert board.empty_display_type == "IMAGE"
    return board


def drawn_pixel_to_world(board, pixel):
    """Where Blender's overlay draws ``pixel`` of an image empty, written out from its code
    (overlay_image: the unit quad [-1, 1]^2 scaled by image_aspect * 0.5 * empty_drawsize and moved
    by ima_ofs * 2 + 1 of that; image rows run bottom-up), independently of reconstruct.marks."""
    w, h = board.data.size
    ax, ay = board.data.display_aspect
    sx, sy = (1.0, ay / ax) if ax > ay else ((ax / ay, 1.0) if ax < ay else (1.0, 1.0))
    x, y = w * sx, h * sy
    aspect = (1.0, y / x) if x > y else (x / y, 1.0)
    m = board.matrix_world.copy()
    col_x = m.col[0].xyz * (aspect[0] * 0.5 * board.empty_display_size)
    col_y = m.col[1].xyz * (aspect[1] * 0.5 * board.empty_display_size)
    ofs = board.empty_image_offset
    origin = m.col[3].xyz + col_x * (ofs[0] * 2 + 1) + col_y * (ofs[1] * 2 + 1)
    qx, qy = 2 * pixel[0] / w - 1, 1 - 2 * pixel[1] / h
    return origin + col_x * qx + col_y * qy


def test_the_photo_and_its_68_markers(mods, ict_env, empty_scene):
    bpy.context.scene.cursor.location = (1.0, 2.0, 3.0)
    board = place(EINSTEIN)
    assert tuple(board.data.size) == (817, 1024) and board.data.filepath == EINSTEIN
    assert tuple(board.location) == (1.0, 2.0, 3.0) and board.empty_image_depth == "BACK"
    marks = mods.marks.markers(board)
    assert sorted(marks) == list(range(68))
    assert marks[30].name == "einstein_photo_30_nose" and marks[0].name == "einstein_photo_00_jaw"
    assert all(m.parent == board and m.lock_location[2] and m.empty_display_type == "PLAIN_AXES"
               for m in marks.values())
    pts = mods.marks.read_marks(board)
    model = mods.pipeline.photo_model(ict_env)
    assert np.array_equal(pts, mods.plane.mean_face_landmarks(model, (817, 1024)))
    # upright, facing the front view: the image's top above its bottom, its left at -x
    bpy.context.view_layer.update()
    top, bottom = marks[27].matrix_world.translation, marks[8].matrix_world.translation
    assert top.z > bottom.z and abs(top.y - 2.0) < 1e-6
    assert marks[36].matrix_world.translation.x < marks[45].matrix_world.translation.x


def test_without_mediapipe_markers_start_from_the_mean_face(mods, ict_env, empty_scene):
    try:
        import mediapipe  # noqa: F401
        pytest.skip("mediapipe is installed here")
    except ImportError:
        pass
    with pytest.raises(RuntimeError, match="mediapipe, which is not installed.*place them by hand"):
        bpy.ops.facetensor.face_from_photo(filepath=EINSTEIN)  # no landmark file: detection, which says so
    board = place(EINSTEIN, start="AUTO")
    assert mods.marks.add_photo_marks(bpy.context, EINSTEIN, "AUTO")[1] == "the mean face (mediapipe is not installed)"
    model = mods.pipeline.photo_model(ict_env)
    assert np.array_equal(mods.marks.read_marks(board), mods.plane.mean_face_landmarks(model, (817, 1024)))


@pytest.mark.parametrize("photo, landmarks", [(EINSTEIN, EINSTEIN_PTS), (TAKEO, TAKEO_PTS)],
                         ids=["einstein.jpg", "takeo.ppm (packed: Blender cannot read PPM)"])
def test_markers_at_a_files_points_give_the_files_fit(mods, ict_env, empty_scene, photo, landmarks):
    board = place(photo)
    assert bpy.ops.facetensor.load_photo_marks(filepath=landmarks) == {"FINISHED"}
    want = mods.io_landmarks.read_image_landmarks(landmarks)
    assert np.array_equal(mods.marks.read_marks(board), want)
    _, _, from_marks, _ = mods.marks.face_from_marks(bpy.context, board, size=64)
    from_file = mods.pipeline.reconstruct_photo(photo, landmarks, ict_path=ict_env, texture_size=64)[0]
    assert np.abs(from_marks.projected - from_file.projected).max() < 1e-6
    assert np.abs(from_marks.vertices - from_file.vertices).max() < 1e-9
    assert from_marks.source == f"{board.name} (markers)"
    # without the pixels they were placed at, the markers' locations alone give the file's points
    # to single precision, through the plane Blender draws the photo on
    for marker in mods.marks.markers(board).values():
        del marker[mods.marks.PIXEL_KEY]
    assert np.abs(mods.marks.read_marks(board) - want).max() < 1e-3


def test_a_marker_anywhere_gives_the_pixel_under_it(mods, ict_env, empty_scene):
    """However the photo is moved, turned, scaled, offset or stretched, a marker put where Blender
    draws pixel p reads as p (to single precision: Blender's locations are floats)."""
    board = place(EINSTEIN)
    board.matrix_world = Matrix.Translation((0.3, -2, 1)) @ Matrix.Rotation(0.4, 4, "Z") @ Matrix.Diagonal(
        (1.5, 0.7, 2.0, 1.0))
    board.empty_display_size = 2.5
    board.empty_image_offset = (-0.1, -0.8)
    board.data.display_aspect = (1.0, 1.25)
    bpy.context.view_layer.update()
    marks = mods.marks.markers(board)
    targets = {0: (10.5, 20.25), 30: (408.5, 512.0), 67: (800.0, 1000.0), 8: (0.0, 1024.0)}
    for i, p in targets.items():
        marks[i].matrix_world = Matrix.Translation(drawn_pixel_to_world(board, p))
    bpy.context.view_layer.update()
    pts = mods.marks.read_marks(board)
    for i, p in targets.items():
        assert np.abs(pts[i] - p).max() < 2e-3, (i, pts[i], p)


def test_a_moved_marker_moves_its_point_and_the_fit(mods, ict_env, empty_scene):
    board = place(EINSTEIN)
    mods.marks.load_marks(board, EINSTEIN_PTS)
    want = mods.io_landmarks.read_image_landmarks(EINSTEIN_PTS)
    _, _, before, _ = mods.marks.face_from_marks(bpy.context, board, size=64)
    marker = mods.marks.markers(board)[48]  # a mouth corner, 12 px right and 5 px down
    extent = mods.plane.ImagePlane(817, 1024).extent()
    marker.location += Vector((12 / 817 * extent[0], -5 / 1024 * extent[1], 0))
    pts = mods.marks.read_marks(board)
    assert np.abs(pts[48] - (want[48] + [12, 5])).max() < 1e-3
    assert np.array_equal(np.delete(pts, 48, 0), np.delete(want, 48, 0))
    _, _, after, _ = mods.marks.face_from_marks(bpy.context, board, size=64)
    assert np.abs(after.landmarks[48] - before.landmarks[48] - [12, 5]).max() < 1e-3
    assert np.abs(after.projected - before.projected).max() > 0.5
    assert np.abs(after.vertices - before.vertices).max() > 1e-3


def test_a_deleted_marker_is_a_missing_point(mods, ict_env, empty_scene, tmp_path):
    board = place(EINSTEIN)
    mods.marks.load_marks(board, EINSTEIN_PTS)
    bpy.data.objects.remove(mods.marks.markers(board)[8])  # the chin, hidden by a beard, say
    pts = mods.marks.read_marks(board)
    assert np.isnan(pts[8]).all() and np.isfinite(np.delete(pts, 8, 0)).all()
    bpy.context.view_layer.objects.active = board
    with pytest.warns(UserWarning, match="1 of 68 landmarks missing"):
        assert bpy.ops.facetensor.face_from_marks(texture_size=64) == {"FINISHED"}
    assert bpy.context.view_layer.objects.active.type == "MESH"
    with pytest.warns(UserWarning, match="1 of 68 landmarks missing"):
        _, _, fit, _ = mods.marks.face_from_marks(bpy.context, board, size=64)
    assert np.isnan(fit.landmarks[8]).all() and np.isnan(fit.projected[8]).all() and fit.landmark_vertices[8] == -1
    assert "1 of 68 landmarks missing" in fit.warnings
    # saved: .pts has no missing points (refused, nothing written); .json keeps it as null
    bpy.context.view_layer.objects.active = board
    with pytest.raises(RuntimeError, match=r"a\.pts: 1 of 68 landmarks are missing"):
        bpy.ops.facetensor.save_photo_marks(filepath=str(tmp_path / "a.pts"))
    assert bpy.ops.facetensor.save_photo_marks(filepath=str(tmp_path / "a.json")) == {"FINISHED"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]
    back = mods.io_landmarks.read_image_landmarks(str(tmp_path / "a.json"))
    assert np.array_equal(np.isnan(back), np.isnan(pts)) and np.array_equal(back[~np.isnan(back)], pts[~np.isnan(pts)])
    # Restore puts it back where it started (the mean face), the others staying where they are
    assert bpy.ops.facetensor.restore_photo_marks() == {"FINISHED"}
    model = mods.pipeline.photo_model(ict_env)
    restored = mods.marks.read_marks(board)
    assert np.array_equal(restored[8], mods.plane.mean_face_landmarks(model, (817, 1024))[8])
    assert np.array_equal(np.delete(restored, 8, 0), np.delete(pts, 8, 0))
    assert mods.marks.markers(board)[8].name == "einstein_photo_08_jaw"
    # loading the file back restores the deleted marker
    bpy.data.objects.remove(mods.marks.markers(board)[8])
    assert bpy.ops.facetensor.load_photo_marks(filepath=EINSTEIN_PTS) == {"FINISHED"}
    assert np.array_equal(mods.marks.read_marks(board), mods.io_landmarks.read_image_landmarks(EINSTEIN_PTS))


def test_saved_pts_reads_back_as_the_markers(mods, ict_env, empty_scene, tmp_path):
    board = place(EINSTEIN)
    mods.marks.markers(board)[30].location.x += 0.01  # moved: its pixel comes from where it is
    pts = mods.marks.read_marks(board)
    bpy.context.view_layer.objects.active = board
    assert bpy.ops.facetensor.save_photo_marks(filepath=str(tmp_path / "e.pts")) == {"FINISHED"}
    assert np.array_equal(mods.io_landmarks.read_image_landmarks(str(tmp_path / "e.pts")), pts)


def test_too_few_markers_fail_with_the_scene_unchanged(mods, ict_env, empty_scene):
    board = place(EINSTEIN)
    mods.marks.load_marks(board, EINSTEIN_PTS)
    for i, marker in mods.marks.markers(board).items():
        if i >= 7:
            bpy.data.objects.remove(marker)
    bpy.context.view_layer.objects.active = board
    before = snapshot()
    counts = (len(bpy.data.images), len(bpy.data.materials), len(bpy.data.cameras), len(bpy.data.meshes))
    with pytest.raises(RuntimeError, match=r"einstein_photo \(markers\): 7 landmarks present; the fit needs at least"):
        bpy.ops.facetensor.face_from_marks(texture_size=64)
    assert snapshot() == before
    assert (len(bpy.data.images), len(bpy.data.materials), len(bpy.data.cameras), len(bpy.data.meshes)) == counts
    assert sorted(mods.marks.markers(board)) == list(range(7))


def test_a_marker_off_the_photo_a_duplicate_or_no_image_is_refused(mods, ict_env, empty_scene):
    board = place(EINSTEIN)
    marks = mods.marks.markers(board)
    marks[30].location.x += 10.0  # far off the photo's right edge
    bpy.context.view_layer.objects.active = board
    before = snapshot()
    with pytest.raises(RuntimeError, match="landmark 30 .* lies outside the 817 x 1024 image"):
        bpy.ops.facetensor.face_from_marks(texture_size=64)
    assert snapshot() == before
    copy = marks[12].copy()
    bpy.context.collection.objects.link(copy)
    with pytest.raises(RuntimeError, match="landmark 12 has two markers"):
        bpy.ops.facetensor.face_from_marks(texture_size=64)
    bpy.data.objects.remove(copy)
    board.data = None  # the image empty's image cleared: its pixels are not where the markers are
    with pytest.raises(RuntimeError, match="einstein_photo: the image empty has lost its image"):
        bpy.ops.facetensor.face_from_marks(texture_size=64)


def test_a_bad_photo_places_nothing(mods, ict_env, empty_scene, tmp_path):
    bad = tmp_path / "broken.jpg"
    bad.write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    before = snapshot()
    images = len(bpy.data.images)
    with pytest.raises(RuntimeError, match="broken.jpg"):
        bpy.ops.facetensor.add_photo_marks(filepath=str(bad))
    assert snapshot() == before and len(bpy.data.images) == images


def test_the_panels_by_hand_section(mods, ict_env, empty_scene):
    panel = mods.panels.FACETENSOR_PT_face_from_photo
    log = draw_panel(panel, SimpleNamespace(active_object=None))
    assert ("operator", "facetensor.add_photo_marks") in log and ("operator", "facetensor.face_from_marks") not in log
    board = place(EINSTEIN)
    bpy.data.objects.remove(mods.marks.markers(board)[5])
    for active in (board, mods.marks.markers(board)[30]):  # the photo, or one of its markers
        log = draw_panel(panel, SimpleNamespace(active_object=active))
        assert ("label", "einstein_photo: 67 of 68 placed") in log
        ops = ("load_photo_marks", "save_photo_marks", "restore_photo_marks", "face_from_marks")
        assert {("operator", f"facetensor.{op}") for op in ops} <= set(log)
