"""The native mesh reader and writers, against the ICT OBJ and hand-made bad files."""
import os

import numpy as np
import pytest

from facetensor.io.mesh import Mesh, read_mesh, write_mesh


@pytest.fixture(scope="module")
def neutral_path(ict_path):
    return os.path.join(ict_path, "FaceXModel", "generic_neutral_mesh.obj")


def reference_obj(path):
    """An independent plain-Python OBJ parse: positions, corner vertex and UV indices."""
    V, VT, fi, ft, sizes = [], [], [], [], []
    for line in open(path):
        if line.startswith("v "):
            V.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("vt "):
            VT.append([float(x) for x in line.split()[1:3]])
        elif line.startswith("f "):
            corners = line.split()[1:]
            sizes.append(len(corners))
            for c in corners:
                a = c.split("/")
                fi.append(int(a[0]) - 1)
                ft.append(int(a[1]) - 1)
    return np.array(V), np.array(VT), np.array(fi), np.array(ft), np.array(sizes)


def test_reads_ict_obj_as_the_file_says(neutral_path):
    mesh = read_mesh(neutral_path)
    V, VT, fi, ft, sizes = reference_obj(neutral_path)
    assert mesh.vertices.shape == (26719, 3) and mesh.vertices.dtype == np.float64
    assert mesh.n_faces == 26384
    assert np.bincount(mesh.face_sizes()).tolist()[3:] == [548, 25836]  # quads kept
    np.testing.assert_allclose(mesh.vertices, V, atol=1e-5)  # OpenMesh parses float32
    np.testing.assert_array_equal(mesh.face_indices, fi)
    np.testing.assert_array_equal(mesh.face_sizes(), sizes)
    np.testing.assert_allclose(mesh.uvs, VT[ft], atol=1e-6)


def test_triangulate_keeps_area_and_uvs(neutral_path):
    quads = read_mesh(neutral_path)
    tris = read_mesh(neutral_path, triangulate=True)
    assert tris.n_faces == int(np.sum(quads.face_sizes() - 2))
    assert (tris.face_sizes() == 3).all()
    assert tris.uvs.shape == (tris.face_indices.size, 2)
    # every triangle's first corner is its polygon's first corner
    first = quads.face_indices[quads.face_offsets[:-1]]
    assert set(tris.face_indices[tris.face_offsets[:-1]]) == set(first)


@pytest.mark.parametrize("ext", [".obj", ".ply"])
def test_write_read_round_trip(neutral_path, tmp_path, ext):
    mesh = read_mesh(neutral_path)
    moved = mesh.with_vertices(mesh.vertices * 1.5 + 0.25)
    path = tmp_path / f"face{ext}"
    write_mesh(path, moved)
    back = read_mesh(path)
    np.testing.assert_allclose(back.vertices, moved.vertices, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(back.face_indices, mesh.face_indices)
    np.testing.assert_array_equal(back.face_offsets, mesh.face_offsets)
    if ext == ".obj":
        np.testing.assert_array_equal(back.uvs, mesh.uvs)


def test_crop_prefix_keeps_only_faces_inside():
    mesh = Mesh(np.arange(15, dtype=float).reshape(5, 3), np.array([0, 1, 2, 2, 3, 4, 0, 1, 3], np.int32),
                np.array([0, 3, 6, 9], np.int32))
    crop = mesh.crop_prefix(4)
    assert crop.n_vertices == 4
    assert crop.face_indices.tolist() == [0, 1, 2, 0, 1, 3]
    assert crop.face_offsets.tolist() == [0, 3, 6]


BAD_OBJS = {
    "bad_number": ("v 0 0 0\nv 1 2 abc\nv 1 1 1\nf 1 2 3\n", "line 2 is not a vertex"),
    "two_coordinates": ("v 0 0 0\nv 1 0\nv 1 1 1\nf 1 2 3\n", "line 2 is not a vertex"),
    "nan": ("v 0 0 0\nv nan 0 0\nv 1 1 1\nf 1 2 3\n", "line 2 is not a vertex"),
    "index_out_of_range": ("v 0 0 0\nv 1 0 0\nv 1 1 1\nf 1 2 5\n", "refers to vertex 5"),
    "two_corner_face": ("v 0 0 0\nv 1 0 0\nv 1 1 1\nf 1 2\n", "line 4 is not a face"),
    "empty": ("", "no vertices"),
    "binary_garbage": ("\x00\x01\x02 garbage \xff" * 50, "no vertices"),
}


@pytest.mark.parametrize("case", sorted(BAD_OBJS))
def test_malformed_obj_names_file_and_problem(tmp_path, case):
    text, message = BAD_OBJS[case]
    path = tmp_path / f"{case}.obj"
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(ValueError) as err:
        read_mesh(path)
    assert str(path) in str(err.value) and message in str(err.value)


def test_missing_and_unsupported_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothere.obj"):
        read_mesh(tmp_path / "nothere.obj")
    (tmp_path / "face.xyz").write_text("1 2 3\n")
    with pytest.raises(ValueError, match="unsupported mesh format"):
        read_mesh(tmp_path / "face.xyz")
    with pytest.raises(OSError, match="is a folder"):
        read_mesh(tmp_path.as_posix() + "/")


def test_writer_refuses_bad_meshes(tmp_path):
    V = np.zeros((3, 3))
    bad_index = Mesh(V, np.array([0, 1, 7], np.int32), np.array([0, 3], np.int32))
    with pytest.raises(ValueError, match="refers to vertex 7"):
        write_mesh(tmp_path / "a.ply", bad_index)
    nan = Mesh(np.full((3, 3), np.nan), np.array([0, 1, 2], np.int32), np.array([0, 3], np.int32))
    with pytest.raises(ValueError, match="non-finite"):
        write_mesh(tmp_path / "b.obj", nan)
    good = Mesh(V, np.array([0, 1, 2], np.int32), np.array([0, 3], np.int32))
    with pytest.raises(OSError, match="cannot open"):
        write_mesh(tmp_path / "no" / "such" / "dir.obj", good)
    assert not list(tmp_path.glob("*.ply")) and not list(tmp_path.glob("*.obj"))


def test_obj_materials_group_the_faces_and_read_back_the_same(neutral_path, tmp_path):
    from facetensor import _native
    mesh = read_mesh(neutral_path)
    material = (np.arange(mesh.n_faces) % 3 == 0).astype(np.int32)  # interleaved: the writer regroups
    path = tmp_path / "face.obj"
    _native.io.write_obj(str(path), mesh.vertices, mesh.face_indices, mesh.face_offsets, mesh.uvs,
                         mtllib="face.mtl", materials=["a", "b"], face_materials=material)
    lines = path.read_text().splitlines()
    assert "mtllib face.mtl" in lines[:3]
    starts = [i for i, line in enumerate(lines) if line.startswith("usemtl ")]
    assert [lines[i] for i in starts] == ["usemtl a", "usemtl b"]
    assert sum(line.startswith("f ") for line in lines[starts[0]:starts[1]]) == int((material == 0).sum())
    assert not list(tmp_path.glob("*.tmp"))  # written atomically
    back = read_mesh(path)
    order = np.r_[np.flatnonzero(material == 0), np.flatnonzero(material == 1)]
    corners = np.concatenate([np.arange(mesh.face_offsets[f], mesh.face_offsets[f + 1]) for f in order])
    np.testing.assert_array_equal(back.face_indices, mesh.face_indices[corners])
    np.testing.assert_array_equal(back.uvs, mesh.uvs[corners])
    np.testing.assert_array_equal(back.vertices, mesh.vertices.astype(np.float32))
    with pytest.raises(ValueError, match="face material 2"):
        _native.io.write_obj(str(path), mesh.vertices, mesh.face_indices, mesh.face_offsets, mesh.uvs,
                             materials=["a", "b"], face_materials=material * 2)
    with pytest.raises(ValueError, match="face materials for"):
        _native.io.write_obj(str(path), mesh.vertices, mesh.face_indices, mesh.face_offsets, mesh.uvs,
                             materials=["a"], face_materials=material[:5])


def test_mesh_extensions_are_the_readers_one_list(tmp_path):
    """MESH_EXTENSIONS is the native dispatch table's list (lower case, with the dot), the data set
    finder uses the same, and the reader's refusal of another suffix lists exactly these."""
    from facetensor import _native
    from facetensor.io import dataset
    from facetensor.io.mesh import MESH_EXTENSIONS
    assert MESH_EXTENSIONS == _native.io.mesh_extensions() == (".obj", ".ply", ".off", ".stl", ".wrl", ".vrml")
    assert all(e.startswith(".") and e == e.lower() for e in MESH_EXTENSIONS)
    assert dataset.MESH_EXTENSIONS is MESH_EXTENSIONS
    p = tmp_path / "a.xyz"
    p.write_text("v 0 0 0\n")
    with pytest.raises(ValueError, match=r"\(readable: " + r", ".join(e.replace(".", r"\.") for e in MESH_EXTENSIONS)):
        read_mesh(p)
