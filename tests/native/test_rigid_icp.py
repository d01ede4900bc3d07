"""The kd-tree nearest neighbours, vertex normals and rigid point-to-plane ICP (issue 4's rigid step)."""
import os

import numpy as np
import pytest

from facetensor import _native
from facetensor.io.mesh import read_mesh

nn = _native.register


def rigid_icp(source, target, normals, source_normals=None, initial_R=None, initial_t=None, **options):
    o = nn.RigidIcpOptions()
    for name, value in options.items():
        setattr(o, name, value)
    return nn.rigid_icp(source, target, normals, source_normals, _native.core.Similarity(initial_R, initial_t), o)


def brute_force(points, queries, k, max_distance=np.inf):
    """Nearest first, equal distances by the smaller index; -1 / inf beyond the radius or past n."""
    d = ((queries[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    idx = np.empty((len(queries), k), np.int64)
    dist = np.empty((len(queries), k))
    for r in range(len(queries)):
        order = np.lexsort((np.arange(len(points)), d[r]))[:k]
        order = order[d[r, order] <= max_distance ** 2]
        idx[r] = -1
        dist[r] = np.inf
        idx[r, : len(order)] = order
        dist[r, : len(order)] = d[r, order]
    return idx, dist


@pytest.mark.parametrize("k", [1, 5])
def test_kd_tree_matches_brute_force(k):
    rng = np.random.default_rng(k)
    points = rng.normal(size=(3000, 3)) * [3.0, 1.0, 0.2]  # anisotropic, like a face
    queries = rng.normal(size=(400, 3)) * 2.0
    tree = nn.NearestNeighbours(points)
    assert tree.n_points == 3000
    idx, dist = tree.query(queries, k=k)
    assert idx.dtype == np.int64 and idx.shape == (400, k) and dist.shape == (400, k)
    ref_idx, ref_dist = brute_force(points, queries, k)
    np.testing.assert_array_equal(idx, ref_idx)
    np.testing.assert_allclose(dist, ref_dist, rtol=1e-12, atol=1e-14)
    # Points of the set find themselves at distance 0.
    self_idx, self_dist = tree.query(points[:50], k=1)
    np.testing.assert_array_equal(self_idx[:, 0], np.arange(50))
    assert (self_dist == 0).all()


def test_kd_tree_ties_and_duplicates_follow_the_smaller_index():
    # Integer grid points, each twice: every query has many exactly equal distances.
    grid = np.stack(np.meshgrid(*[np.arange(5.0)] * 3, indexing="ij"), -1).reshape(-1, 3)
    points = np.vstack([grid, grid[::-1]])
    rng = np.random.default_rng(3)
    queries = np.vstack([rng.integers(0, 5, size=(60, 3)).astype(float), grid[:20] + 0.5])
    tree = nn.NearestNeighbours(points)
    for k in (1, 5, 12):
        idx, dist = tree.query(queries, k=k)
        ref_idx, ref_dist = brute_force(points, queries, k)
        np.testing.assert_array_equal(idx, ref_idx)
        np.testing.assert_array_equal(dist, ref_dist)


def test_kd_tree_radius_threads_and_small_sets():
    rng = np.random.default_rng(7)
    points = rng.random((5000, 3))
    queries = rng.random((3000, 3)) * 1.4 - 0.2  # some outside the cloud
    tree = nn.NearestNeighbours(points)
    idx, dist = tree.query(queries, k=4, max_distance=0.05)
    ref_idx, ref_dist = brute_force(points, queries[:500], 4, max_distance=0.05)
    np.testing.assert_array_equal(idx[:500], ref_idx)
    np.testing.assert_allclose(dist[:500], ref_dist, rtol=1e-12)
    assert (idx == -1).any() and (idx >= 0).any()  # the radius does cut some
    one = tree.query(queries, k=4, threads=1)
    two = tree.query(queries, k=4, threads=2)
    np.testing.assert_array_equal(one[0], two[0])
    np.testing.assert_array_equal(one[1], two[1])
    # Fewer points than k: the rest is -1 / inf.
    idx, dist = nn.NearestNeighbours(points[:2]).query(queries[:3], k=3)
    assert (idx[:, 2] == -1).all() and np.isinf(dist[:, 2]).all() and (idx[:, :2] >= 0).all()


def test_kd_tree_bad_input():
    with pytest.raises(ValueError, match="empty"):
        nn.NearestNeighbours(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="n x 3"):
        nn.NearestNeighbours(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="2-D"):
        nn.NearestNeighbours(np.zeros(6))
    with pytest.raises(ValueError, match="non-finite"):
        nn.NearestNeighbours(np.array([[0.0, 0, 0], [np.nan, 0, 0]]))
    tree = nn.NearestNeighbours(np.eye(3))
    with pytest.raises(ValueError, match="k must be"):
        tree.query(np.zeros((1, 3)), k=0)
    with pytest.raises(ValueError, match="non-finite"):
        tree.query(np.array([[np.inf, 0, 0]]))
    with pytest.raises(ValueError, match="q x 3"):
        tree.query(np.zeros((1, 4)))


def uv_sphere(radius=2.0, n_lat=24, n_lon=48, centre=(1.0, -2.0, 0.5)):
    """A closed sphere: poles + rings, triangles counter-clockwise seen from outside."""
    lat = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    lon = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    ring = np.stack([np.outer(np.sin(lat), np.cos(lon)), np.outer(np.sin(lat), np.sin(lon)),
                     np.outer(np.cos(lat), np.ones_like(lon))], -1).reshape(-1, 3)
    V = np.vstack([[0, 0, 1], ring, [0, 0, -1]])
    top, bottom = 0, len(V) - 1
    tris = []
    for j in range(n_lon):
        j2 = (j + 1) % n_lon
        tris.append([top, 1 + j, 1 + j2])
        for i in range(n_lat - 2):
            a, b = 1 + i * n_lon + j, 1 + i * n_lon + j2
            c, d = a + n_lon, b + n_lon
            tris += [[a, c, d], [a, d, b]]
        last = 1 + (n_lat - 2) * n_lon
        tris.append([last + j, bottom, last + j2])
    return V * radius + centre, np.array(tris, np.int32), np.array(centre)


def test_vertex_normals_of_a_sphere_point_outward():
    V, T, centre = uv_sphere()
    N = nn.vertex_normals(V, T)
    assert N.shape == V.shape
    np.testing.assert_allclose(np.linalg.norm(N, axis=1), 1, atol=1e-12)
    radial = (V - centre) / np.linalg.norm(V - centre, axis=1)[:, None]
    cosines = (N * radial).sum(1)
    assert cosines.min() > 0.995, cosines.min()  # outward, close to radial
    # Reversed winding reverses them.
    np.testing.assert_allclose(nn.vertex_normals(V, T[:, ::-1].copy()), -N, atol=1e-12)


def test_vertex_normals_are_area_weighted():
    # Vertex 0 is on a big triangle in the z = 0 plane and a small one in the x = 0 plane.
    V = np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0], [0, 0, 1], [0, 1, 0], [9, 9, 9]], float)
    T = np.array([[0, 1, 2], [0, 3, 4]], np.int32)
    N = nn.vertex_normals(V, T)
    expected = np.array([0, 0, 16.0]) + np.array([-1.0, 0, 0])  # the cross products, twice the areas
    np.testing.assert_allclose(N[0], expected / np.linalg.norm(expected), atol=1e-12)
    np.testing.assert_allclose(N[1], [0, 0, 1], atol=1e-12)
    np.testing.assert_array_equal(N[5], 0)  # on no triangle
    with pytest.raises(ValueError, match="outside"):
        nn.vertex_normals(V, np.array([[0, 1, 6]], np.int32))
    with pytest.raises(ValueError, match="m x 3"):
        nn.vertex_normals(V, np.array([[0, 1, 2, 3]], np.int32))


def rotation(axis, degrees):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    a = np.radians(degrees)
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def angle_between(R1, R2):
    return np.degrees(np.arccos(np.clip((np.trace(R1 @ R2.T) - 1) / 2, -1, 1)))


@pytest.fixture(scope="module")
def face(ict_path):
    mesh = read_mesh(os.path.join(ict_path, "FaceXModel", "generic_neutral_mesh.obj")).crop_prefix(9409)
    return mesh.vertices, mesh.triangles()


def perturbed_pair(face, seed=0, degrees=10.0, shift=1.0, noise=0.02, scale=1.0):
    """Target: the face moved by (scale, R, t), with its normals. Source: the face with noise, 20 % of
    the points dropped and 5 % outliers 30-60 cm away. Returns the truth and the outliers' mask."""
    V, T = face
    rng = np.random.default_rng(seed)
    R = rotation(rng.normal(size=3), degrees)
    t = rng.normal(size=3)
    t *= shift / np.linalg.norm(t)
    target = scale * V @ R.T + t
    normals = nn.vertex_normals(target, T)
    keep = rng.random(len(V)) >= 0.2
    source = V[keep] + rng.normal(scale=noise, size=(keep.sum(), 3))
    n_out = int(round(0.05 * len(source)))
    far = rng.normal(size=(n_out, 3))
    far *= rng.uniform(30, 60, size=(n_out, 1)) / np.linalg.norm(far, axis=1, keepdims=True)
    source = np.vstack([source, V.mean(0) + far])
    outlier = np.r_[np.zeros(keep.sum(), bool), np.ones(n_out, bool)]
    return source, target, normals, R, t, outlier, keep


@pytest.mark.parametrize("rejection", [dict(reject_distance=2.0), dict(reject_factor=3.0)])
def test_icp_recovers_a_known_pose(face, rejection):
    source, target, normals, R, t, outlier, _ = perturbed_pair(face)
    r = rigid_icp(source, target, normals, **rejection)
    assert angle_between(r.transform.R, R) < 0.05, angle_between(r.transform.R, R)
    assert np.linalg.norm(r.transform.t - t) < 0.01, np.linalg.norm(r.transform.t - t)
    assert r.transform.s == 1.0 and r.converged and r.iterations < 50
    np.testing.assert_allclose(r.transform.R @ r.transform.R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r.transform.R) > 0
    # Every far outlier is rejected, nearly every real point kept.
    mask = r.inlier_mask
    assert mask.dtype == bool and mask.shape == (len(source),) and r.n_inliers == mask.sum()
    assert not mask[outlier].any()
    assert mask[~outlier].mean() > 0.95
    # Residuals: about the noise on the face, tens of cm for the outliers.
    res = r.residuals
    assert res.shape == (len(source),)
    assert np.median(res[~outlier]) < 0.05 and res[outlier].min() > 10
    assert r.final_rms < 0.03
    rms = r.rms
    assert len(rms) == r.iterations and rms[-1] < 0.1 * rms[0]


def test_icp_with_an_initial_transform_and_scale(face):
    source, target, normals, R, t, outlier, _ = perturbed_pair(face, seed=1, degrees=25, shift=3.0, scale=1.05)
    # A rough start (5 degrees and 1 cm off), then solve for the scale as well.
    R0 = rotation([1, 2, 3], 5) @ R
    t0 = t + np.array([0.6, -0.5, 0.6])
    r = rigid_icp(source, target, normals, initial_R=R0, initial_t=t0, reject_distance=3.0,
                          with_scale=True, tolerance=1e-9)
    assert abs(r.transform.s - 1.05) < 1e-3
    assert angle_between(r.transform.R, R) < 0.05 and np.linalg.norm(r.transform.t - t) < 0.02
    # Without the scale it cannot fit as well.
    fixed = rigid_icp(source, target, normals, initial_R=R0, initial_t=t0, reject_distance=3.0)
    assert fixed.transform.s == 1.0 and fixed.final_rms > r.final_rms


def test_icp_normal_angle_rejection(face):
    V, T = face
    source, target, normals, R, t, outlier, keep = perturbed_pair(face, seed=2)
    src_normals = np.vstack([nn.vertex_normals(V, T)[keep], np.tile([0, 0, 1.0], (outlier.sum(), 1))])
    r = rigid_icp(source, target, normals, source_normals=src_normals, reject_angle_degrees=30.0,
                          reject_distance=2.0)
    assert angle_between(r.transform.R, R) < 0.05 and np.linalg.norm(r.transform.t - t) < 0.01
    assert r.inlier_mask[~outlier].mean() > 0.9
    # Flipped source normals disagree almost everywhere at the solution.
    flipped = rigid_icp(source, target, normals, initial_R=r.transform.R, initial_t=r.transform.t,
                                source_normals=-src_normals, reject_angle_degrees=30.0, max_iterations=0)
    assert flipped.iterations == 0 and flipped.n_inliers < 0.05 * len(source)


def test_icp_bad_input(face):
    source, target, normals, *_ = perturbed_pair(face)
    with pytest.raises(ValueError, match="source points are empty"):
        rigid_icp(np.zeros((0, 3)), target, normals)
    with pytest.raises(ValueError, match="target points are empty"):
        rigid_icp(source, np.zeros((0, 3)), np.zeros((0, 3)))
    bad = source.copy()
    bad[10, 1] = np.nan
    with pytest.raises(ValueError, match="source points has a non-finite value .* row 10"):
        rigid_icp(bad, target, normals)
    with pytest.raises(ValueError, match="n x 3"):
        rigid_icp(source[:, :2].copy(), target, normals)
    with pytest.raises(ValueError, match="target normals must be"):
        rigid_icp(source, target, normals[:-1])
    with pytest.raises(ValueError, match="unit"):
        rigid_icp(source, target, normals * 2)
    with pytest.raises(ValueError, match="not a rotation"):
        rigid_icp(source, target, normals, initial_R=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="Similarity: t"):
        rigid_icp(source, target, normals, initial_t=[1.0, 2.0])
    with pytest.raises(ValueError, match="source normals must be"):
        rigid_icp(source, target, normals, source_normals=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="only 0 pairs survive"):
        rigid_icp(source + 100, target, normals, reject_distance=1.0)
    with pytest.raises(ValueError, match="reject_distance"):
        rigid_icp(source, target, normals, reject_distance=0.0)
    # A flat target leaves sliding in its plane free.
    plane = np.stack(np.meshgrid(np.arange(20.0), np.arange(20.0), [0.0]), -1).reshape(-1, 3)
    up = np.tile([0, 0, 1.0], (len(plane), 1))
    with pytest.raises(ValueError, match="do not fix the motion"):
        rigid_icp(plane[::3] + [0.1, 0.2, 0.3], plane, up)
