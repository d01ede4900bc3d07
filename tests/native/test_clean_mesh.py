"""Mesh cleaning (issue 4, 'Cleaning and normalisation'): degenerate faces, small
components, spikes, small holes, on the ICT face area and on the real scan james."""
import os

import numpy as np
import pytest

from facetensor import _native
from facetensor.io.mesh import read_mesh
from tests.data_paths import shared_data


def counts(cleaning):
    return {step.name: step.count for step in cleaning.steps}

FACE_AREA = 9409


@pytest.fixture(scope="module")
def face(ict_path):
    mesh = read_mesh(os.path.join(ict_path, "FaceXModel", "generic_neutral_mesh.obj")).crop_prefix(FACE_AREA)
    V = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    T = np.ascontiguousarray(mesh.triangles(), dtype=np.int32)
    return V, T


def loops_of(V, T):
    return _native.preprocess.boundary_loops(T, len(V))


def boundary_vertices(V, T):
    return set(np.concatenate(loops_of(V, T)).tolist())


def far_apart_interior(V, T, count, min_distance, seed):
    """count vertices off every boundary (and off the 1-ring of one), at least min_distance apart."""
    near_boundary = boundary_vertices(V, T)
    for tri in T:
        if near_boundary.intersection(tri.tolist()):
            near_boundary.update(tri.tolist())
    rng = np.random.default_rng(seed)
    chosen = []
    for i in rng.permutation(len(V)):
        if i in near_boundary:
            continue
        if all(np.linalg.norm(V[i] - V[j]) >= min_distance for j in chosen):
            chosen.append(int(i))
        if len(chosen) == count:
            break
    assert len(chosen) == count
    return np.array(chosen)


def edge_uses(T):
    e = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return counts


def test_clean_face_comes_back_unchanged(face):
    V, T = face
    loops = loops_of(V, T)
    assert [len(l) for l in loops][0] > 150 and len(loops) == 4  # the outer boundary, mouth and two eyes
    r = _native.preprocess.clean_mesh(V, T)
    assert counts(r) == {"degenerate_faces": 0, "spikes": 0, "small_components": 0, "holes_filled": 0}
    np.testing.assert_array_equal(r.vertices, V)
    np.testing.assert_array_equal(r.triangles, T)
    np.testing.assert_array_equal(r.kept_vertex, np.arange(len(V)))
    np.testing.assert_array_equal(r.kept_face, np.arange(len(T)))
    np.testing.assert_array_equal(r.vertex_map, np.arange(len(V)))
    assert r.triangles.dtype == np.int32 and r.kept_vertex.dtype == np.int64


def test_degenerate_faces_are_removed(face):
    V, T = face
    a, b = T[100, 0], T[100, 1]
    mid = len(V)
    V2 = np.vstack([V, (V[a] + V[b]) / 2])  # a vertex on an edge, used only by a zero-area triangle
    bad = np.array([[5, 5, 6], [7, 8, 7], [a, mid, b], [9, 9, 9]], np.int32)
    T2 = np.vstack([T[:50], bad[:2], T[50:], bad[2:]])
    r = _native.preprocess.remove_degenerate_faces(V2, T2)
    assert r.count == 4 and r.removed_vertices == 0
    np.testing.assert_array_equal(r.triangles, T)
    np.testing.assert_array_equal(r.kept_face, np.r_[np.arange(50), np.arange(52, len(T) + 2)])
    np.testing.assert_array_equal(r.vertices, V2)
    # A tiny but proper triangle stays below the default tolerance's reach ...
    V3 = np.vstack([V, V[a] + 1e-3 * (V[b] - V[a]) + [0, 0, 1e-3]])
    T3 = np.vstack([T, [[a, b, mid]]]).astype(np.int32)
    assert _native.preprocess.remove_degenerate_faces(V3, T3).count == 0
    # ... and goes with a larger one.
    assert len(T) not in _native.preprocess.remove_degenerate_faces(V3, T3, relative_area=1e-2).kept_face
    # The whole pipeline also drops the vertex left unreferenced.
    c = _native.preprocess.clean_mesh(V2, T2)
    assert counts(c)["degenerate_faces"] == 4
    np.testing.assert_array_equal(c.vertices, V)
    np.testing.assert_array_equal(c.triangles, T)
    assert c.vertex_map[mid] == -1


def test_small_floating_piece_is_removed_with_correct_maps(face):
    V, T = face
    # A small grid patch (4 x 4 vertices, 18 triangles) 40 cm away, placed *before* the face in the arrays.
    g = np.array([[x, y, 0.0] for y in range(4) for x in range(4)]) * 0.5 + [40.0, 0, 0]
    quads = [(y * 4 + x, y * 4 + x + 1, (y + 1) * 4 + x + 1, (y + 1) * 4 + x) for y in range(3) for x in range(3)]
    piece = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], np.int32)
    V2 = np.vstack([g, V])
    T2 = np.vstack([T[:1000] + len(g), piece, T[1000:] + len(g)]).astype(np.int32)
    r = _native.preprocess.remove_small_components(V2, T2, min_vertices=100, min_fraction=0.05)
    assert r.count == 1 and r.removed_vertices == 16
    np.testing.assert_array_equal(r.vertices, V)
    np.testing.assert_array_equal(r.triangles, T)
    np.testing.assert_array_equal(r.kept_vertex, np.arange(len(V)) + 16)
    np.testing.assert_array_equal(r.kept_face, np.r_[np.arange(1000), np.arange(1000 + 18, len(T2))])
    c = _native.preprocess.clean_mesh(V2, T2)
    assert counts(c)["small_components"] == 1
    np.testing.assert_array_equal(c.vertex_map[:16], -1)
    np.testing.assert_array_equal(c.vertex_map[16:], np.arange(len(V)))
    np.testing.assert_array_equal(c.vertices[c.vertex_map[16:]], V)
    # With a threshold below its size, the piece stays; as a fraction of the largest it goes again.
    assert _native.preprocess.remove_small_components(V2, T2, min_vertices=10, min_fraction=0.0).count == 0
    assert _native.preprocess.remove_small_components(V2, T2, min_vertices=1, min_fraction=0.01).count == 1


def test_spikes_are_found_and_only_they(face):
    V, T = face
    N = _native.register.vertex_normals(V, T)
    spikes = far_apart_interior(V, T, 6, 3.0, seed=4)
    V2 = V.copy()
    V2[spikes] += 3.0 * N[spikes]  # 3 cm along the normal (units are cm)
    r = _native.preprocess.remove_spikes(V2, T)
    assert r.count == len(spikes)
    np.testing.assert_array_equal(r.kept_vertex, np.setdiff1d(np.arange(len(V)), spikes))
    assert not np.isin(r.kept_vertex[r.triangles], spikes).any()
    # Every triangle without a spike is kept.
    np.testing.assert_array_equal(r.kept_face, np.flatnonzero(~np.isin(T, spikes).any(axis=1)))
    # The pipeline then fills the hole each spike left: back to the face's four boundary loops.
    c = _native.preprocess.clean_mesh(V2, T)
    assert counts(c)["spikes"] == len(spikes) and counts(c)["holes_filled"] == len(spikes)
    assert len(loops_of(c.vertices, c.triangles)) == 4
    assert (c.kept_vertex == -1).sum() == len(spikes) and len(c.vertices) == len(V)
    # A filled hole's new vertex lies near where the surface was (within one edge length).
    added = c.vertices[c.kept_vertex == -1]
    nearest = np.linalg.norm(added[:, None] - V[spikes][None], axis=2).min(axis=1)
    assert nearest.max() < 0.5


def test_small_holes_are_filled_and_outer_boundary_kept(face):
    V, T = face
    before = loops_of(V, T)
    centres = far_apart_interior(V, T, 3, 3.0, seed=7)
    T2 = T[~np.isin(T, centres).any(axis=1)]
    holed = loops_of(V, T2)
    assert len(holed) == len(before) + 3
    r = _native.preprocess.fill_small_holes(V, T2, max_edges=30)
    assert r.count == 3
    after = loops_of(r.vertices, r.triangles)
    assert len(after) == len(before)
    assert sorted(map(len, after)) == sorted(map(len, before))
    assert set(after[0].tolist()) == set(before[0].tolist())  # the outer boundary, untouched
    # The filled mesh is manifold where it was: every edge used by one or two triangles.
    assert edge_uses(r.triangles).max() == 2
    # The patches face the way the surface does.
    new = r.triangles[r.kept_face == -1]
    P = r.vertices
    n_new = np.cross(P[new[:, 1]] - P[new[:, 0]], P[new[:, 2]] - P[new[:, 0]])
    added = np.flatnonzero(r.kept_vertex == -1)
    assert len(added) == 3
    for v in added:
        centre = centres[np.argmin(np.linalg.norm(V[centres] - P[v], axis=1))]
        assert np.linalg.norm(V[centre] - P[v]) < 0.5
        fan = n_new[(new == v).any(axis=1)].sum(axis=0)
        old = T[(T == centre).any(axis=1)]
        was = np.cross(V[old[:, 1]] - V[old[:, 0]], V[old[:, 2]] - V[old[:, 0]]).sum(axis=0)
        assert fan @ was > 0.5 * np.linalg.norm(fan) * np.linalg.norm(was)
    # A hole whose rim has a flipped triangle is no closed loop any more, and is left open.
    hole = holed[-1]
    assert len(hole) <= 12 and not set(hole.tolist()) & set(before[0].tolist())
    rim = np.flatnonzero(np.isin(T2, hole).sum(axis=1) == 2)[0]
    T3 = T2.copy()
    T3[rim] = T3[rim, ::-1]
    flipped = _native.preprocess.fill_small_holes(V, T3)
    assert flipped.count == 2
    # A hole bigger than max_edges stays open.
    assert _native.preprocess.fill_small_holes(V, T2, max_edges=3).count == 0


def test_bad_input_gives_clear_value_errors(face):
    V, T = face
    bad = V.copy()
    bad[10, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        _native.preprocess.clean_mesh(bad, T)
    T_bad = T.copy()
    T_bad[3, 2] = len(V)
    with pytest.raises(ValueError, match="outside"):
        _native.preprocess.clean_mesh(V, T_bad)
    T_neg = T.copy()
    T_neg[0, 0] = -1
    with pytest.raises(ValueError, match="outside"):
        _native.preprocess.remove_spikes(V, T_neg)
    with pytest.raises(ValueError, match="no vertices"):
        _native.preprocess.clean_mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int32))
    with pytest.raises(ValueError, match="no triangles"):
        _native.preprocess.fill_small_holes(V, np.zeros((0, 3), np.int32))
    with pytest.raises(ValueError, match="n x 3"):
        _native.preprocess.clean_mesh(V[:, :2], T)
    with pytest.raises(ValueError, match="m x 3"):
        _native.preprocess.remove_degenerate_faces(V, T[:, :2])
    with pytest.raises(ValueError, match="max_edges"):
        _native.preprocess.fill_small_holes(V, T, max_edges=2)


def test_real_scan_james():
    path = shared_data() / "scans" / "james" / "james.obj"
    if not path.is_file():
        pytest.fail(f"the james scan is not at {path}")
    mesh = read_mesh(path)
    V = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    T = np.ascontiguousarray(mesh.triangles(), dtype=np.int32)
    loops = loops_of(V, T)
    assert len(loops) >= 5  # a real scan: an outer border and several holes or pieces
    r = _native.preprocess.clean_mesh(V, T)
    kept = r.kept_vertex[r.kept_vertex >= 0]
    assert len(kept) > 0.95 * len(V)
    np.testing.assert_array_equal(r.vertices[r.kept_vertex >= 0], V[kept])
    after = loops_of(r.vertices, r.triangles)
    assert 1 <= len(after) < len(loops)
    assert len(after[0]) == len(loops[0])  # the outer boundary is left alone
    assert sum(counts(r).values()) > 0
