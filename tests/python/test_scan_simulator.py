"""The raw-scan simulator (facetensor_lab.scan_simulator) on ICT faces (face area)."""

import numpy as np
import pytest

from facetensor.data import ict as ictmod
from facetensor.io.mesh import read_mesh
from facetensor.units import mm_summary
from facetensor_lab import scan_simulator as sim
from facetensor_lab.scan_simulator import ScanParams, correspondence_error_mm, simulate_scan

SMALL = 8000  # target vertices for most tests (fast; a little sparser than the 9,409-vertex template)


@pytest.fixture(scope="module")
def model(ict_path):
    return ictmod.load_ict(ict_path)


@pytest.fixture(scope="module")
def face(model):
    """A non-neutral face: a random identity with a little smile, face area only."""
    rng = np.random.default_rng(11)
    e = model.expression_vector({"mouthSmile_L": 0.4, "mouthSmile_R": 0.4})
    V = model.compose(rng.normal(size=model.n_identity), e, n_vertices=ictmod.FACE_AREA)
    return model.neutral.crop_prefix(ictmod.FACE_AREA).with_vertices(V)


@pytest.fixture(scope="module")
def scan(face):
    return simulate_scan(face, seed=5, target_vertices=SMALL, scale_range=(0.9, 1.1),
                         max_rotation_deg=180)


def template_points(face, tri, bary):
    T = face.triangles()
    return np.einsum("kc,kcd->kd", bary, face.vertices[T[tri]])


def closest_distance(points, scan, vertices):
    """Brute force: distance of each point to the scan's surface with ``vertices``."""
    S = scan.mesh.triangles()
    out = []
    for p in points:
        q, _ = sim._closest_on_triangles(np.repeat(p[None], len(S), 0), np.arange(len(S)), vertices, S)
        out.append(np.sqrt(((q - p) ** 2).sum(1)).min())
    return np.array(out)


# --- tessellation, reproducibility ------------------------------------------------------

def test_same_seed_same_scan_other_seed_other_scan(face):
    kw = dict(target_vertices=SMALL, eye_holes=True, n_patches=2, n_spikes=3, noise_normal_sd=0.02)
    a, b = simulate_scan(face, seed=7, **kw), simulate_scan(face, seed=7, **kw)
    c = simulate_scan(face, seed=8, **kw)
    for name in ("clean_vertices", "source_triangle", "source_barycentric", "template_truth",
                 "rotation", "translation", "spike_vertices"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.mesh.face_indices, b.mesh.face_indices)
    assert not np.allclose(a.rotation, c.rotation)
    assert a.mesh.n_vertices != c.mesh.n_vertices or not np.array_equal(a.source_triangle, c.source_triangle)


def test_corruptions_use_independent_streams(face):
    """Switching noise on changes neither the tessellation nor the pose."""
    a = simulate_scan(face, seed=3, target_vertices=SMALL)
    b = simulate_scan(face, seed=3, target_vertices=SMALL, noise_iso_sd=0.05)
    np.testing.assert_array_equal(a.clean_vertices, b.clean_vertices)
    np.testing.assert_array_equal(a.rotation, b.rotation)
    assert not np.allclose(a.mesh.vertices, b.mesh.vertices)


@pytest.mark.parametrize("target", [3000, 30000])
def test_vertex_count_near_target_and_a_new_tessellation(face, target):
    s = simulate_scan(face, seed=1, target_vertices=target)
    assert 0.95 * target <= s.mesh.n_vertices <= 1.03 * target
    tri = s.mesh.triangles()
    assert np.array_equal(s.mesh.face_offsets, np.arange(0, 3 * len(tri) + 1, 3))
    assert tri.min() >= 0 and tri.max() < s.mesh.n_vertices
    assert np.all((tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2]))
    assert np.unique(tri).size == s.mesh.n_vertices  # no isolated vertices
    # the scan's vertices are mostly not template vertices
    assert np.mean(np.isclose(s.source_barycentric.max(1), 1.0)) < 0.5
    # every template vertex has truth when nothing is cut away
    assert s.has_truth.all()


# --- ground truth -----------------------------------------------------------------------

def test_barycentric_truth_reproduces_the_clean_scan(face, scan):
    b = scan.source_barycentric
    assert np.all(b >= 0) and np.allclose(b.sum(1), 1.0)
    posed = scan.to_scan(template_points(face, scan.source_triangle, b))
    np.testing.assert_allclose(posed, scan.clean_vertices, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(scan.mesh.vertices, scan.clean_vertices)  # no noise asked


def test_template_truth_lies_on_the_scan_surface(face, scan):
    ok = scan.has_truth
    S = scan.mesh.triangles()
    tri, bary = scan.truth_triangle[ok], scan.truth_barycentric[ok]
    assert np.all(tri >= 0) and np.all(bary >= -1e-12) and np.allclose(bary.sum(1), 1.0)
    on_surface = np.einsum("kc,kcd->kd", bary, scan.clean_vertices[S[tri]])
    np.testing.assert_allclose(on_surface, scan.template_truth[ok], rtol=0, atol=1e-10)
    assert np.all(scan.truth_triangle[~ok] == -1) and np.isnan(scan.template_truth[~ok]).all()
    # and it is the nearest surface point to the true (posed) template vertex
    posed = scan.to_scan(face.vertices)
    d = np.linalg.norm(scan.template_truth - posed, axis=1)
    rng = np.random.default_rng(0)
    some = rng.choice(np.flatnonzero(ok), 25, replace=False)
    np.testing.assert_allclose(d[some], closest_distance(posed[some], scan, scan.clean_vertices),
                               rtol=1e-9, atol=1e-12)


def test_inverse_pose_recovers_the_template(face, scan):
    R = scan.rotation
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    assert 0.9 <= scan.scale <= 1.1
    np.testing.assert_allclose(scan.to_template(scan.to_scan(face.vertices)), face.vertices, atol=1e-10)
    back = scan.to_template(scan.template_truth)
    d = np.linalg.norm(back - face.vertices, axis=1)
    # the truth is on the scan's (chordal) surface: within the tessellation's error
    assert np.median(d) < 0.01 and np.percentile(d, 95) < 0.1 and d.max() < 0.4
    np.testing.assert_allclose(scan.to_template(scan.clean_vertices),
                               template_points(face, scan.source_triangle, scan.source_barycentric),
                               atol=1e-10)


# --- holes, crop, spikes, noise -----------------------------------------------------------

@pytest.mark.parametrize("kind,kw", [("eyes", dict(eye_holes=True)),
                                     ("nostrils", dict(nostril_holes=True)),
                                     ("patches", dict(n_patches=3, patch_radius=0.8))])
def test_holes_remove_their_regions(face, model, kind, kw):
    full = simulate_scan(face, seed=2, target_vertices=SMALL)
    s = simulate_scan(face, seed=2, target_vertices=SMALL, **kw)
    region = s.removed_template[kind]
    assert region.size > 0
    touched = np.isin(face.triangles()[s.source_triangle], region).any(1)
    assert not touched.any()
    # same seed, same tessellation: exactly the touching vertices went (and a few left isolated)
    went = np.isin(face.triangles()[full.source_triangle], region).any(1).sum()
    assert went > 0 and went <= full.mesh.n_vertices - s.mesh.n_vertices <= 1.1 * went + 5
    assert np.isnan(s.template_truth[region]).all()
    assert s.has_truth.sum() >= face.n_vertices - region.size - s.removed_template["uncovered"].size
    if kind == "eyes":
        lm = model.landmarks68
        centres = [face.vertices[lm[36:42]].mean(0), face.vertices[lm[42:48]].mean(0)]
        d = np.min([np.linalg.norm(face.vertices[region] - c, axis=1) for c in centres], axis=0)
        assert d.max() < 2.5  # both eyes, nothing else
        assert np.isin(lm[36:48], region).all()  # the eye outlines (the eyes are open holes)
    if kind == "nostrils":
        assert np.isin(model.landmarks68[[32, 34]], region).all()


def test_crop_radius_respected(face):
    R = 7.0
    s = simulate_scan(face, seed=4, target_vertices=SMALL, crop_radius=R, scale_range=(1.2, 1.2))
    tip = s.to_scan(face.vertices[sim.NOSE_TIP][None])[0]
    d = np.linalg.norm(s.clean_vertices - tip, axis=1)
    assert d.max() <= s.scale * R + 1e-9
    far = np.linalg.norm(face.vertices - face.vertices[sim.NOSE_TIP], axis=1) > R
    assert far.any() and np.array_equal(np.flatnonzero(far), s.removed_template["crop"])
    assert np.isnan(s.template_truth[far]).all() and s.has_truth[~far].mean() > 0.97


def test_spikes_are_far_from_the_surface(face):
    s = simulate_scan(face, seed=6, target_vertices=SMALL, n_spikes=5, spike_length=1.5)
    assert s.spike_vertices.size == 5 and np.unique(s.spike_vertices).size == 5
    moved = np.linalg.norm(s.mesh.vertices - s.clean_vertices, axis=1)
    np.testing.assert_allclose(moved[s.spike_vertices], 1.5, rtol=1e-9)
    others = np.setdiff1d(np.arange(s.mesh.n_vertices), s.spike_vertices)
    assert np.all(moved[others] == 0)
    assert np.all(closest_distance(s.mesh.vertices[s.spike_vertices], s, s.clean_vertices) > 0.5)


def test_noise_has_the_requested_spread(face):
    s = simulate_scan(face, seed=9, target_vertices=SMALL, noise_normal_sd=0.05)
    r = s.mesh.vertices - s.clean_vertices
    assert 0.045 < np.sqrt((r ** 2).sum(1).mean()) < 0.055
    s = simulate_scan(face, seed=9, target_vertices=SMALL, noise_iso_sd=0.03)
    r = s.mesh.vertices - s.clean_vertices
    assert np.all((0.027 < r.std(0)) & (r.std(0) < 0.033))


# --- measurement, files, errors ---------------------------------------------------------

def test_correspondence_error_zero_for_truth_and_1mm_for_a_1mm_shift(face):
    s = simulate_scan(face, seed=0, target_vertices=SMALL, eye_holes=True, crop_radius=8.0)
    pred = np.where(np.isnan(s.template_truth), 123.0, s.template_truth)  # NaN rows are ignored
    err, idx = correspondence_error_mm(pred, s)
    assert idx.size == s.has_truth.sum() < face.n_vertices
    assert np.all(err == 0)
    err, _ = correspondence_error_mm(pred + [0.1, 0.0, 0.0], s)
    np.testing.assert_allclose(err, 1.0, rtol=1e-9)
    err, _ = correspondence_error_mm((pred + [0.0, 0.06, 0.08]) * 10, _in_mm(s), units="mm")
    np.testing.assert_allclose(err, 1.0, rtol=1e-9)
    summary = mm_summary(err)
    assert summary["n"] == idx.size and np.isclose(summary["p95"], 1.0)


def _in_mm(s):
    from dataclasses import replace
    return replace(s, template_truth=s.template_truth * 10)


def test_write_scan_and_truth(face, tmp_path):
    s = simulate_scan(face, seed=1, target_vertices=3000, nostril_holes=True, n_spikes=2)
    sim.write_scan(s, tmp_path / "scan.ply", tmp_path / "truth.npz")
    sim.write_scan(s, tmp_path / "scan.obj")
    for name in ("scan.ply", "scan.obj"):
        m = read_mesh(tmp_path / name)
        assert m.n_vertices == s.mesh.n_vertices and m.n_faces == s.mesh.n_faces
        np.testing.assert_allclose(m.vertices, s.mesh.vertices, atol=1e-5)
    with np.load(tmp_path / "truth.npz", allow_pickle=False) as z:
        np.testing.assert_array_equal(z["source_triangle"], s.source_triangle)
    t = sim.read_truth(tmp_path / "truth.npz")
    assert t["params"] == s.params
    np.testing.assert_array_equal(t["template_truth"], s.template_truth)
    np.testing.assert_array_equal(t["removed_nostrils"], s.removed_template["nostrils"])
    np.testing.assert_array_equal(t["spike_vertices"], s.spike_vertices)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a facetensor-simulated-scan-truth"):
        sim.read_truth(tmp_path / "other.npz")


def test_corruption_presets_each_run(face):
    presets = sim.corruption_presets(target_vertices=3000)
    assert {"clean", "noise", "eyes", "nostrils", "patches", "spikes", "crop", "holes_noise",
            "all"} <= set(presets)
    for name, params in presets.items():
        s = simulate_scan(face, params, seed=1)
        err, idx = correspondence_error_mm(s.template_truth, s)
        assert np.all(err == 0) and 0 < idx.size <= face.n_vertices, name
    assert s.spike_vertices.size == 10 and "crop" in s.removed_template and "eyes" in s.removed_template
    p = ScanParams.scanner_like(target_vertices=3000)
    assert p.eye_holes and p.crop_radius == 10.0 and simulate_scan(face, p).mesh.n_vertices < 3000


@pytest.mark.parametrize("kw,match", [
    (dict(target_vertices=10), "target_vertices"),
    (dict(target_vertices=2.5e4 + 0.5), "target_vertices"),
    (dict(noise_normal_sd=-0.1), "noise_normal_sd"),
    (dict(crop_radius=0.0), "crop_radius"),
    (dict(scale_range=(1.2, 0.8)), "scale_range"),
    (dict(max_rotation_deg=270), "max_rotation_deg"),
    (dict(n_spikes=-1), "n_spikes"),
    (dict(n_patches=1.5), "n_patches"),
    (dict(patch_radius=0), "patch_radius"),
    (dict(subdivision=1, target_vertices=30000), "too many"),
    (dict(seed=-1), "seed"),
])
def test_bad_parameters_raise_clear_errors(face, kw, match):
    with pytest.raises(ValueError, match=match):
        simulate_scan(face, **kw)


def test_bad_inputs_raise_clear_errors(face):
    with pytest.raises(ValueError, match="Mesh"):
        simulate_scan(face.vertices)
    with pytest.raises(ValueError, match="landmarks68"):
        simulate_scan(face, eye_holes=True, landmarks68=[0, 1, 2])
    with pytest.raises(ValueError, match="unknown scan parameter.*eye_hole"):
        simulate_scan(face, eye_hole=True)
    s = simulate_scan(face, seed=0, target_vertices=3000)
    with pytest.raises(ValueError, match="shape"):
        correspondence_error_mm(np.zeros((10, 3)), s)
    with pytest.raises(ValueError, match="units"):
        correspondence_error_mm(s.template_truth, s, units="inch")
