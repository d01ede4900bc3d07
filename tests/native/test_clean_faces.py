"""clean_faces (C++ preprocess, io.mesh.clean_faces): the faces Blender refuses as invalid geometry
(a repeated vertex, the same vertices as another face) and faces without area go, then the
vertices only removed faces used (a vertex the file leaves loose stays); quads, order, UVs and
colours of what is kept stay."""
import numpy as np
import pytest

from facetensor import _native
from facetensor.errors import InputError
from facetensor.io.mesh import Mesh, clean_faces, describe_cleaning


def polygon_mesh(faces, vertices, uvs=True, colors=False):
    idx = np.array([v for f in faces for v in f], np.int32)
    off = np.concatenate([[0], np.cumsum([len(f) for f in faces])]).astype(np.int32)
    uv = (np.arange(idx.size * 2, dtype=np.float32).reshape(-1, 2) if uvs else None)
    col = (np.arange(len(vertices) * 3, dtype=np.float32).reshape(-1, 3) / 100 if colors else None)
    return Mesh(np.asarray(vertices, np.float64), idx, off, uv, "scan.obj", col)


# A unit grid of 3 x 3 vertices: two quads and two triangles, then the faces to clean.
GRID = [[x, y, 0.0] for y in range(3) for x in range(3)] + [[5.0, 5.0, 5.0], [0.5, 0.0, 0.0]]
GOOD = [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7], [4, 8, 7]]
BAD = [[4, 1, 0, 3],      # the first quad again, rotated: a duplicate
       [7, 4, 3],         # the first triangle reversed: a duplicate
       [3, 4, 7],         # the first triangle again
       [1, 1, 2],         # a repeated vertex
       [0, 10, 1],        # collinear (vertex 10 lies on edge 0-1): no area
       [3, 6, 6, 7]]      # a repeated vertex in a quad
# vertex 6 is then used only by a removed face, vertex 10 only by the collinear one; vertex 9 is loose
# in the file itself, and stays


def test_duplicate_degenerate_faces_and_unused_vertices_are_removed():
    mesh = polygon_mesh(GOOD + BAD, GRID, colors=True)
    cleaned, removed = clean_faces(mesh)
    assert removed == {"degenerate_faces": 3, "duplicate_faces": 3, "unused_vertices": 2}
    assert describe_cleaning(removed) == "3 duplicate faces, 3 degenerate faces and 2 unused vertices removed"
    kept = [v for v in range(len(GRID)) if v not in (6, 10)]
    np.testing.assert_array_equal(cleaned.vertices, np.asarray(GRID)[kept])
    renumber = {old: new for new, old in enumerate(kept)}
    faces = [cleaned.face_indices[a:b].tolist() for a, b in zip(cleaned.face_offsets[:-1], cleaned.face_offsets[1:],
                                                               strict=True)]
    assert faces == [[renumber[v] for v in f] for f in GOOD]
    # UVs per corner and colours per vertex follow their faces and vertices
    kept_faces = [0, 1, 2, 3]
    corners = np.concatenate([np.arange(mesh.face_offsets[f], mesh.face_offsets[f + 1]) for f in kept_faces])
    np.testing.assert_array_equal(cleaned.uvs, mesh.uvs[corners])
    np.testing.assert_array_equal(cleaned.colors, mesh.colors[kept])
    assert cleaned.source == "scan.obj"


def test_a_loose_vertex_of_a_clean_mesh_stays():
    """A loose vertex is not invalid geometry: a clean mesh keeps its vertex count and order (a
    model-topology head must), and nothing is reported."""
    mesh = polygon_mesh(GOOD, GRID)  # vertices 9 and 10 used by no face
    cleaned, removed = clean_faces(mesh)
    assert cleaned is mesh and not any(removed.values())
    cleaned, removed = clean_faces(polygon_mesh(GOOD + [[1, 1, 2]], GRID))  # one bad face: 9 and 10 still stay
    assert removed == {"degenerate_faces": 1, "duplicate_faces": 0, "unused_vertices": 0}
    assert len(cleaned.vertices) == len(GRID)


def test_a_clean_mesh_comes_back_as_it_is():
    mesh = polygon_mesh(GOOD + [[3, 6, 7]], GRID[:9])
    cleaned, removed = clean_faces(mesh)
    assert cleaned is mesh and not any(removed.values()) and describe_cleaning(removed) == ""
    raw = _native.preprocess.clean_faces(mesh.vertices, mesh.face_indices, mesh.face_offsets, mesh.uvs,
                                         np.zeros((0, 3), np.float32))
    np.testing.assert_array_equal(raw.kept_face, np.arange(5))
    np.testing.assert_array_equal(raw.face_indices, mesh.face_indices)


def test_unused_vertices_can_be_kept_and_thin_faces_kept_below_the_threshold():
    mesh = polygon_mesh(GOOD + [[0, 10, 1]], GRID, uvs=False)
    raw = _native.preprocess.clean_faces(mesh.vertices, mesh.face_indices, mesh.face_offsets,
                                         np.zeros((0, 2), np.float32), np.zeros((0, 3), np.float32),
                                         drop_unused_vertices=False)
    assert (raw.degenerate_faces, raw.unused_vertices, len(raw.vertices)) == (1, 0, len(GRID))
    thin = [[0.0, 0, 0], [1, 0, 0], [0.5, 1e-3, 0]] + GRID[3:9]
    _, removed = clean_faces(polygon_mesh([[0, 1, 2]] + GOOD[2:], thin))
    assert removed["degenerate_faces"] == 0  # thin, but with an area: kept


def test_nothing_left_and_bad_input_are_input_errors_naming_the_mesh():
    with pytest.raises(InputError, match=r"scan.obj: clean_faces: no face is left: 2 degenerate and 0 duplicate"):
        clean_faces(polygon_mesh([[0, 1, 1], [0, 10, 1]], GRID))
    bad = polygon_mesh(GOOD, GRID)
    with pytest.raises(InputError, match="refers to vertex 99"):
        clean_faces(Mesh(bad.vertices, np.where(bad.face_indices == 8, 99, bad.face_indices).astype(np.int32),
                         bad.face_offsets, None, "scan.obj"))
    no_faces = Mesh(np.asarray(GRID), np.zeros(0, np.int32), np.zeros(1, np.int32), None, "points.ply")
    assert clean_faces(no_faces)[0] is no_faces  # a point cloud: nothing to clean


def test_obj_faces_with_a_repeated_vertex_are_read_as_the_file_says_then_cleaned(tmp_path):
    path = tmp_path / "scan.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 1 2\nf 1 3 4\nf 3 1 2\n")
    from facetensor.io.mesh import read_mesh
    mesh = read_mesh(path)
    assert mesh.face_indices.tolist() == [0, 1, 2, 0, 0, 1, 0, 2, 3, 2, 0, 1]
    cleaned, removed = clean_faces(mesh)
    assert removed == {"degenerate_faces": 1, "duplicate_faces": 1, "unused_vertices": 0}
    assert cleaned.face_indices.tolist() == [0, 1, 2, 0, 2, 3] and cleaned.source == str(path)
