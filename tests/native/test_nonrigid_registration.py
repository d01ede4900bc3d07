"""Closest points on meshes, the model-based fit and optimal-step non-rigid ICP (native core)."""
import numpy as np
import pytest

from facetensor import _native
from facetensor.data import ict as ictmod

reg = _native.register
RULES = ("reject_distance", "reject_factor", "reject_angle_degrees", "reject_boundary", "neighbours", "threads")


def options(cls, **values):
    """An options object of cls with the given fields set (correspondence rules into .rules)."""
    o = cls()
    for name, value in values.items():
        if name == "stages":
            value = [reg.NonrigidStage(*st) for st in value]
        if name == "solver":
            value = getattr(reg.NonrigidSolver, value)
        setattr(o.rules if name in RULES else o, name, value)
    return o


def nonrigid_icp(V, T, surf, landmark_vertices=None, landmark_points=None, **values):
    return reg.nonrigid_icp(V, T, surf, landmark_vertices, landmark_points, options(reg.NonrigidIcpOptions, **values))


def fit_morphable_model(mean, basis, sd, T, surf, landmark_vertices=None, landmark_points=None, **values):
    return reg.fit_morphable_model(mean, basis, sd, T, surf, landmark_vertices, landmark_points,
                                   options=options(reg.MorphableModelFitOptions, **values))


def grid(n=25, size=10.0):
    """An n x n vertex grid in the z = 0 plane, triangulated."""
    x, y = np.meshgrid(np.linspace(0, size, n), np.linspace(0, size, n))
    V = np.c_[x.ravel(), y.ravel(), np.zeros(n * n)]
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    T = np.r_[np.c_[a, b, d], np.c_[a, d, c]].astype(np.int32)
    return V, T


def brute_closest(V, T, p):
    best = (np.inf, None)
    for tri in T:
        a, b, c = V[tri]
        bary = _native_closest_bary(p, a, b, c)
        q = bary @ V[tri]
        d = np.linalg.norm(q - p)
        if d < best[0]:
            best = (d, q)
    return best


def _native_closest_bary(p, a, b, c):
    # dense sampling of the triangle is enough for a brute-force check at 1e-3
    u, v = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    m = u + v <= 1
    bary = np.c_[1 - u[m] - v[m], u[m], v[m]]
    pts = bary @ np.stack([a, b, c])
    return bary[np.argmin(((pts - p) ** 2).sum(1))]


def test_closest_points_match_brute_force():
    rng = np.random.default_rng(0)
    V, T = grid(8, 4.0)
    V[:, 2] = np.sin(V[:, 0]) * 0.5  # a curved sheet
    surf = reg.Surface(V, T)
    Q = rng.uniform([-1, -1, -1], [5, 5, 1], size=(30, 3))
    cp = surf.closest_points(Q, k=3)
    assert cp.points.shape == (30, 3) and cp.triangles.dtype == np.int32
    for q, p, d, tri, bary in zip(Q, cp.points, cp.distances, cp.triangles, cp.barycentric, strict=True):
        ref_d, _ = brute_closest(V, T, q)
        assert d <= ref_d + 2e-3, (d, ref_d)
        np.testing.assert_allclose(bary @ V[T[tri]], p, atol=1e-12)
        assert np.isclose(np.linalg.norm(p - q), d)


def test_surface_boundary_and_normals():
    V, T = grid(5)
    surf = reg.Surface(V, T)
    b = surf.boundary.reshape(5, 5)
    assert b[0].all() and b[-1].all() and b[:, 0].all() and b[:, -1].all()
    assert not b[1:-1, 1:-1].any()
    np.testing.assert_allclose(np.abs(surf.normals[:, 2]), 1)


def test_surface_bad_input():
    V, T = grid(4)
    with pytest.raises(ValueError, match="outside"):
        reg.Surface(V, np.array([[0, 1, 99]], np.int32))
    V[3, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        reg.Surface(V, T)
    with pytest.raises(ValueError, match="no triangles"):
        reg.Surface(V, np.zeros((0, 3), np.int32))


def bent(V, amount=1.5):
    """A smooth non-rigid bend of a grid: a bump in z and a shear in x."""
    W = V.copy()
    W[:, 2] = amount * np.exp(-((V[:, 0] - 5) ** 2 + (V[:, 1] - 5) ** 2) / 8)
    W[:, 0] += 0.05 * V[:, 1]
    return W


def test_nonrigid_icp_fits_a_bent_surface():
    V, T = grid(25)
    target_V, target_T = grid(40)  # another tessellation
    target_V = bent(target_V)
    surf = reg.Surface(target_V, target_T)
    r = nonrigid_icp(V, T, surf, reject_boundary=False)
    assert r.vertices.shape == V.shape
    res = r.residuals
    assert np.median(res) < 0.01 and res.max() < 0.1, (np.median(res), res.max())
    start = surf.closest_points(V).distances
    assert np.median(start) > 0.15 and start.max() > 1.0  # the fit really moved
    stages = r.stages
    assert [s.stiffness for s in stages] == [s.stiffness for s in reg.default_nonrigid_stages()]
    assert stages[-1].rms < stages[0].rms
    assert 1 <= r.factorisations <= r.iterations
    assert r.inlier_mask.all()


def test_nonrigid_icp_stiff_stage_is_nearly_affine():
    V, T = grid(20)
    V = bent(V)  # not flat: data then fix every column of an affine map
    A = np.array([[1.1, 0.1, 0.0], [0.0, 0.9, 0.05], [0.02, 0.0, 1.0]])
    target = V @ A.T + [0.3, -0.2, 0.5]
    surf = reg.Surface(target, T)
    r = nonrigid_icp(V, T, surf, stages=[(100, 0, 30)], reject_boundary=False, reject_angle_degrees=180)
    # a global affine map fits the data exactly and costs no stiffness: the solve finds it
    fit = np.c_[V, np.ones(len(V))]
    coef, *_ = np.linalg.lstsq(fit, r.vertices, rcond=None)
    assert np.abs(fit @ coef - r.vertices).max() < 1e-3
    start = surf.closest_points(V).distances
    assert np.median(r.residuals) < 0.1 * np.median(start)
    assert r.factorisations < r.iterations  # the weights settle: the factorisation is reused


def test_nonrigid_icp_landmarks_pull_the_template():
    V, T = grid(20)
    surf = reg.Surface(V.copy(), T)
    # the target is the same plane; a landmark asks a vertex to slide 1 unit along x
    lm = np.array([210])
    goal = V[lm] + [1.0, 0, 0]
    free = nonrigid_icp(V, T, surf, stages=[(1, 0, 3)])
    pulled = nonrigid_icp(V, T, surf, lm, goal, stages=[(1, 10, 3)])
    assert np.linalg.norm(free.vertices[lm] - V[lm]) < 1e-6
    moved = np.linalg.norm(pulled.vertices[lm] - V[lm])
    assert moved > 0.5, moved
    assert pulled.landmark_rms < 0.5


def test_nonrigid_icp_rejects_far_and_boundary_pairs():
    V, T = grid(20)
    target_V, target_T = grid(20)
    surf = reg.Surface(target_V + [0, 0, 0.2], target_T)
    r = nonrigid_icp(V, T, surf, stages=[(10, 0, 2)])
    mask = r.inlier_mask.reshape(20, 20)
    assert not mask[0].any() and not mask[:, 0].any()  # nearest scan vertex on the boundary
    assert mask[1:-1, 1:-1].all()
    with pytest.raises(ValueError, match="correspondences survive"):
        nonrigid_icp(V, T, surf, reject_distance=0.01)


def test_nonrigid_icp_bad_input():
    V, T = grid(6)
    surf = reg.Surface(V, T)
    with pytest.raises(ValueError, match="landmark"):
        nonrigid_icp(V, T, surf, np.array([0, 1]), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="outside"):
        nonrigid_icp(V, T, surf, np.array([99]), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="both"):
        nonrigid_icp(V, T, surf, np.array([0]))
    with pytest.raises(ValueError, match="stiffness"):
        nonrigid_icp(V, T, surf, stages=[(-1, 0, 2)])
    # an empty schedule is the default one
    assert len(nonrigid_icp(V, T, surf, stages=[]).stages) == len(reg.default_nonrigid_stages())
    bad = V.copy()
    bad[0, 0] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        nonrigid_icp(bad, T, surf)


@pytest.fixture(scope="module")
def ict(ict_path):
    return ictmod.load_ict(ict_path)


def test_fit_morphable_model_recovers_pose_and_coefficients(ict):
    n = ictmod.FACE_AREA
    mean = ict.neutral.vertices[:n]
    T = ict.neutral.crop_prefix(n).triangles()
    k = 10
    basis = ict.identity_deltas[:k, :n].reshape(k, -1).astype(np.float32)
    rng = np.random.default_rng(1)
    c = rng.normal(size=k)
    shape = mean + (c @ basis).reshape(n, 3)
    angle = np.deg2rad(8)
    R = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    s, t = 1.03, np.array([1.0, -2.0, 0.5])
    scan = s * shape @ R.T + t
    surf = reg.Surface(scan, T)
    lm = ict.landmarks68
    fit = fit_morphable_model(mean, basis, np.ones(k), T, surf, lm, scan[lm], iterations=15,
                                  regularisation_end=1e-6)
    err = np.linalg.norm(fit.vertices - scan, axis=1)
    assert err.mean() < 0.01 and np.percentile(err, 95) < 0.02, (err.mean(), np.percentile(err, 95))
    np.testing.assert_allclose(fit.coefficients, c, atol=0.1)
    assert abs(fit.pose.s - s) < 0.01 and np.abs(fit.pose.R - R).max() < 0.01
    assert fit.rms[-1] < 0.1 * fit.rms[0]
    with pytest.raises(ValueError, match="basis"):
        fit_morphable_model(mean, basis[:, :-3], np.ones(k), T, surf)
    with pytest.raises(ValueError, match="sd"):
        fit_morphable_model(mean, basis, np.ones(k - 1), T, surf)


def test_nonrigid_icp_direct_and_iterative_solvers_agree():
    V, T = grid(25)
    target_V, target_T = grid(40)
    surf = reg.Surface(bent(target_V), target_T)
    stages = [(20, 0, 3), (5, 0, 3), (1, 0, 3)]
    direct = nonrigid_icp(V, T, surf, stages=stages, solver="direct", reject_boundary=False)
    iterative = nonrigid_icp(V, T, surf, stages=stages, solver="iterative", cg_tolerance=1e-8,
                                     reject_boundary=False)
    assert np.abs(direct.vertices - iterative.vertices).max() < 1e-4
    assert direct.cg_iterations == 0 and iterative.cg_iterations > 0
    # the default, looser CG tolerance: inexact steps, nearly the same fit (0.3% of the grid at most)
    loose = nonrigid_icp(V, T, surf, stages=stages, reject_boundary=False)
    gap = np.linalg.norm(loose.vertices - direct.vertices, axis=1)
    assert np.median(gap) < 0.005 and gap.max() < 0.03, (np.median(gap), gap.max())
    assert np.median(loose.residuals) < 1.2 * np.median(direct.residuals)
    with pytest.raises(TypeError):
        reg.NonrigidIcpOptions().solver = "magic"
