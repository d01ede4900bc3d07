"""Import Face Mesh on a scan with duplicate and degenerate triangles (issue 11): Blender would refuse
the mesh as invalid geometry; the import removes them and the vertices only they used (a vertex the
file leaves loose stays), keeps the rest in
order with its UVs, and records what it removed on the object."""
import json

import bpy
import numpy as np
import pytest

from .helpers import snapshot

# A 4 x 4 grid of vertices (18 good triangles), then what a real scan may carry.
GRID = [(x, y, 0.1 * x * y) for y in range(4) for x in range(4)]
GOOD = [t for y in range(3) for x in range(3)
        for t in ((4 * y + x, 4 * y + x + 1, 4 * y + x + 5), (4 * y + x, 4 * y + x + 5, 4 * y + x + 4))]
EXTRA = [(8.0, 8.0, 8.0), (1.5, 0.0, 0.0)]  # vertex 16: loose in the file (stays); 17: on the edge 1-2
BAD = [GOOD[0], GOOD[3][::-1], GOOD[5][1:] + GOOD[5][:1], GOOD[7],  # 4 duplicate triangles
       (5, 5, 6), (1, 17, 2)]                                       # a repeated vertex; no area


def write_obj(path, faces, vertices):
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += [f"vt {x / 3} {y / 3}" for x, y, _ in vertices]
    lines += ["f " + " ".join(f"{v + 1}/{v + 1}" for v in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def imported(path):
    assert bpy.ops.facetensor.import_face(filepath=path, scale=1.0) == {"FINISHED"}
    return bpy.context.active_object


def face_list(obj):
    return [tuple(p.vertices) for p in obj.data.polygons]


@pytest.mark.parametrize("ext", [".obj", ".ply"])
def test_import_cleans_duplicate_and_degenerate_triangles(ft, empty_scene, tmp_path, ext):
    vertices = GRID + EXTRA
    obj_path = write_obj(tmp_path / "scan.obj", GOOD + BAD, vertices)
    path = obj_path
    if ext == ".ply":  # the same scan written by the project's PLY writer (no UVs)
        path = str(tmp_path / "scan.ply")
        ft.mesh.write_mesh(path, ft.mesh.read_mesh(obj_path))
    source = ft.mesh.read_mesh(path)
    assert source.n_faces == len(GOOD) + len(BAD), "the file keeps its bad faces for the import to clean"
    obj = imported(path)
    assert json.loads(obj[ft.objects.CLEANING_PROPERTY]) == {"degenerate_faces": 2, "duplicate_faces": 4,
                                                              "unused_vertices": 1}
    assert len(obj.data.vertices) == len(GRID) + 1 and face_list(obj) == GOOD
    np.testing.assert_allclose(ft.objects.base_coordinates(obj), np.array(GRID + EXTRA[:1]), atol=1e-6)
    assert not obj.data.validate(verbose=False)
    if ext == ".obj":
        uv = np.empty(len(obj.data.loops) * 2, np.float32)
        obj.data.uv_layers.active.data.foreach_get("uv", uv)
        want = np.array([[GRID[v][0] / 3, GRID[v][1] / 3] for f in GOOD for v in f], np.float32)
        np.testing.assert_allclose(uv.reshape(-1, 2), want, atol=1e-6)


def test_a_clean_mesh_is_imported_as_it_is(ft, empty_scene, tmp_path):
    obj = imported(write_obj(tmp_path / "clean.obj", GOOD, GRID))
    assert face_list(obj) == GOOD and len(obj.data.vertices) == len(GRID)
    assert ft.objects.CLEANING_PROPERTY not in obj.keys()  # nothing removed, nothing recorded


def test_a_mesh_of_only_degenerate_faces_is_refused_and_nothing_changes(ft, empty_scene, tmp_path):
    path = write_obj(tmp_path / "flat.obj", [(5, 5, 6), (1, 17, 2)], GRID + EXTRA)
    before = snapshot()
    with pytest.raises(RuntimeError, match="flat.obj: clean_faces: no face is left"):
        bpy.ops.facetensor.import_face(filepath=path)
    assert snapshot() == before
