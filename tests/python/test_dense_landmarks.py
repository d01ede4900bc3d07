"""Dense landmarks: the depth render, lifting image points onto the mesh through it, the mediapipe ->
ICT map, and the dense cue in registration. mediapipe itself is optional (requirements-photo.txt):
the test that runs it is skipped, with the reason, when it is not installed."""
import importlib.util

import numpy as np
import pytest

from facetensor import _native
from facetensor.data import ict as ictmod
from facetensor.registration import RegistrationOptions, ict_template, register_scan
from facetensor.registration import dense_landmarks as dl

R = _native.reconstruct


def grid_mesh(n=21, step=0.5, height=lambda x, y: 0.3 * np.sin(x) * np.cos(y)):
    """A height field z = height(x, y) over [-5, 5]^2, facing +z (ICT's axes): vertices, triangles."""
    xs = np.linspace(-step * (n - 1) / 2, step * (n - 1) / 2, n)
    X, Y = np.meshgrid(xs, xs)
    V = np.c_[X.ravel(), Y.ravel(), height(X, Y).ravel()]
    k = np.arange(n * n).reshape(n, n)
    a, b, c, d = k[:-1, :-1].ravel(), k[:-1, 1:].ravel(), k[1:, :-1].ravel(), k[1:, 1:].ravel()
    T = np.r_[np.c_[a, b, d], np.c_[a, d, c]].astype(np.int32)
    return V, T


def test_render_draws_the_nearest_surface_with_its_depth():
    V, T = grid_mesh()
    view = dl.render_view(V, T, size=200)
    depth, tri, image = (np.asarray(view.render.depth), np.asarray(view.render.triangle),
                         np.asarray(view.render.image))
    assert depth.shape == tri.shape == (200, 200) and image.shape == (200, 200, 3) and image.dtype == np.uint8
    assert (tri >= 0).mean() > 0.5 and np.isinf(depth[tri < 0]).all()
    assert (image[tri < 0] == 51).all()  # the background, 0.2 grey
    assert image[tri >= 0].std() > 5    # shaded: the relief shows
    # the camera looks down -z: depth is -z of the surface point drawn at that pixel
    y, x = 100, 100
    centre = np.linalg.solve(np.asarray(view.camera.R)[:2, :2] * view.camera.s,
                             np.array([x + 0.5, y + 0.5]) - np.asarray(view.camera.t))
    assert depth[y, x] == pytest.approx(-0.3 * np.sin(centre[0]) * np.cos(centre[1]), abs=0.02)


def test_a_point_on_the_mesh_is_lifted_to_itself():
    V, T = grid_mesh()
    view = dl.render_view(V, T, size=400)
    rng = np.random.default_rng(0)
    faces = rng.choice(len(T), 50, replace=False)
    w = rng.dirichlet([2, 2, 2], 50)
    truth = np.einsum("kc,kcd->kd", w, V[T[faces]])
    inner = np.abs(truth[:, :2]).max(1) < 4.0  # away from the border, where the window runs off the mesh
    pixels = np.asarray(view.camera.project(truth))
    lifted = np.asarray(R.lift_points(view.render, V, T, view.camera, pixels))
    assert np.isfinite(lifted[inner]).all()
    np.testing.assert_allclose(lifted[inner], truth[inner], atol=1e-3)  # the 3D point, not the pixel's centre


def test_points_off_the_mesh_or_at_a_depth_step_are_nan():
    # two sheets: a step of 3 units at x = 0 (the near one on the right)
    V, T = grid_mesh(height=lambda x, y: np.where(x > 0.01, 3.0, 0.0))
    view = dl.render_view(V, T, size=400)
    cam = view.camera
    points = np.array([[-3.0, 0.0, 0.0], [3.0, 0.0, 3.0], [0.0, 0.0, 0.0], [8.0, 0.0, 0.0]])
    pixels = np.asarray(cam.project(points))
    pixels[3] = [cam.t[0] + 8 * cam.s, cam.t[1]]  # beyond the mesh's edge, inside the image
    pixels = np.vstack([pixels, [[-5.0, 10.0], [np.nan, 3.0]]])  # off the image; not finite
    lifted = np.asarray(R.lift_points(view.render, V, T, cam, pixels))
    np.testing.assert_allclose(lifted[0], points[0], atol=1e-3)
    np.testing.assert_allclose(lifted[1], points[1], atol=1e-3)
    assert np.isnan(lifted[2:]).all(), "on the step, off the mesh, off the image and NaN give no point"


def test_bad_render_arguments_are_refused():
    V, T = grid_mesh(n=3)
    cam = dl.framing_camera(V, dl.FRONT, 64)
    o = R.DepthRenderOptions()
    o.width = 0
    with pytest.raises(ValueError, match="width and height"):
        R.render_depth(V, T, cam, None, o)
    with pytest.raises(ValueError, match="vertex_colours"):
        R.render_depth(V, T, cam, np.ones((2, 3)))
    with pytest.raises(ValueError, match="triangle|index"):
        R.render_depth(V, np.array([[0, 1, 99]], np.int32), cam)
    render = R.render_depth(V, T, cam, np.full((len(V), 3), 0.5))
    with pytest.raises(ValueError, match="k x 2"):
        R.lift_points(render, V, T, cam, np.zeros((3, 3)))


def test_dense_landmarks_with_a_detector_that_sees_the_vertices():
    """The whole route with a stand-in detector that reports 468 known surface points."""
    V, T = grid_mesh(n=31, step=0.3)
    rng = np.random.default_rng(1)
    truth = V[rng.choice(np.flatnonzero(np.abs(V[:, :2]).max(1) < 3.5), dl.N_POINTS, replace=False)]

    def detector(image):
        assert image.shape == (256, 256, 3)
        return np.asarray(detector.camera.project(truth))

    detector.camera = dl.framing_camera(V, dl.FRONT, 256)
    found = dl.dense_landmarks(V, T, size=256, detector=detector)
    assert found.found == [dl.N_POINTS] and found.n_found == dl.N_POINTS
    np.testing.assert_allclose(found.points, truth, atol=1e-3)
    none = dl.dense_landmarks(V, T, size=256, detector=lambda image: None)
    assert none.found == [None] and none.n_found == 0


def test_the_map_file_pairs_mediapipe_points_with_face_area_vertices():
    ids, vertices = dl.mediapipe_map()
    assert ids.ndim == 1 and ids.shape == vertices.shape
    assert len(ids) >= 400, "most of the 468 points map onto the face area"
    assert len(np.unique(ids)) == len(ids) and ids.min() >= 0 and ids.max() < dl.N_POINTS
    assert (np.diff(ids) > 0).all()
    assert vertices.min() >= 0 and vertices.max() < ictmod.FACE_AREA
    # mediapipe's nose tip (1) and chin (152) are mapped, and the nose tip is in front of the chin
    assert {1, 152} <= set(ids.tolist())
    assert "derivation" in dl.MAP_FILE.read_text()


@pytest.fixture(scope="module")
def model(ict_path):
    return ictmod.load_ict(ict_path)


def test_registration_takes_the_dense_points_and_reports_the_cue(model):
    template = ict_template(model)
    ids, vertices = dl.mediapipe_map()
    dense = np.full((dl.N_POINTS, 3), np.nan)
    dense[ids[::2]] = template.mesh.vertices[vertices[::2]]  # half of them found
    t, points, name = dl.registration_landmarks(template, dense,
                                                template.mesh.vertices[template.landmarks["ibug68"]])
    assert name == "ibug68+mediapipe" and points.shape == (68 + len(ids), 3)
    reg = register_scan(template.mesh, t, points, RegistrationOptions(units="cm"), landmark_set=name)
    assert reg.report["cues"][1] == "landmarks: 68 of ibug68"
    assert reg.report["cues"][2].startswith(f"dense-mediapipe: {len(ids[::2])} of {len(ids)} ")
    assert reg.report["landmark_error_mm"]["mean"] < 0.5  # the template onto itself
    with pytest.raises(ValueError, match="468"):
        dl.registration_landmarks(template, dense[:10])


@pytest.mark.skipif(importlib.util.find_spec("mediapipe") is None,
                    reason="mediapipe is not installed (optional: pip install -r requirements-photo.txt)")
def test_mediapipe_finds_the_ict_face_and_its_points_land_on_the_mapped_vertices(model):
    V, T = np.asarray(model.neutral.vertices, np.float64), model.neutral.triangles()
    found = dl.dense_landmarks(V, T, size=512)
    assert found.n_found >= 400
    ids, vertices = dl.mediapipe_map()
    ok = np.isfinite(found.points[ids]).all(1)
    gap = np.linalg.norm(found.points[ids][ok] - V[vertices][ok], axis=1) * 10  # mm
    assert np.median(gap) < 2.0


def test_the_cue_drift_is_zero_for_points_that_follow_the_surface_and_sees_a_slide():
    from facetensor_lab import consistency as cons
    V, T = grid_mesh()
    moved = V + np.c_[0.2 * V[:, 1], np.zeros(len(V)), 0.1 * V[:, 0] ** 2 / 10]  # a shear and a bend
    rng = np.random.default_rng(2)
    faces = rng.choice(len(T), 40, replace=False)
    w = rng.dirichlet([2, 2, 2], 40)
    before = np.einsum("kc,kcd->kd", w, V[T[faces]])
    after = np.einsum("kc,kcd->kd", w, moved[T[faces]])
    after[5] = np.nan  # not found in the expression: left out
    drift = cons.detector_drift_mm(before, after, V, moved, T, 10.0)
    assert drift.shape == (39,) and drift.max() < 1e-6
    slid = after.copy()
    slid[:, 0] += 0.1  # 1 mm along the surface
    np.testing.assert_allclose(cons.detector_drift_mm(before, slid, V, moved, T, 10.0), 1.0, atol=1e-6)
