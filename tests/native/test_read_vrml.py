"""The VRML 2.0 IndexedFaceSet reader (.wrl, the BU-3DFE format), through read_mesh."""
import os

import numpy as np
import pytest

from facetensor.io.mesh import Mesh, read_mesh

QUAD_TRI = """#VRML V2.0 utf8
# a quad and a triangle
Transform { children [
  Shape {
    appearance Appearance { texture ImageTexture { url "face [1].bmp" } }  # brackets in a string
    geometry IndexedFaceSet {
      creaseAngle 0.5
      solid FALSE
      coord Coordinate { point [ 0 0 0, 1 0 0, 1 1 0, 0 1 0, 2 0.5 1e-1 ] }
      coordIndex [ 0, 1, 2, 3, -1, 1, 4, 2, -1 ]
      texCoord TextureCoordinate { point [ 0 0, 1 0, 1 1, 0 1, 0.5 0.25 ] }
      texCoordIndex [ 0 1 2 3 -1 1 4 2 ]
      normal Normal { vector [ 0 0 1 0 0 1 ] }
    }
  }
] }
"""


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_quad_and_triangle_with_uvs(tmp_path):
    mesh = read_mesh(write(tmp_path, "qt.wrl", QUAD_TRI))
    np.testing.assert_array_equal(mesh.vertices, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0.5, 0.1]])
    assert mesh.vertices.dtype == np.float64
    np.testing.assert_array_equal(mesh.face_indices, [0, 1, 2, 3, 1, 4, 2])
    np.testing.assert_array_equal(mesh.face_offsets, [0, 4, 7])
    assert mesh.uvs.dtype == np.float32
    np.testing.assert_array_equal(mesh.uvs, np.float32([[0, 0], [1, 0], [1, 1], [0, 1], [1, 0], [0.5, 0.25], [1, 1]]))
    assert mesh.colors is None
    tri = read_mesh(write(tmp_path, "qt2.wrl", QUAD_TRI), triangulate=True)
    np.testing.assert_array_equal(tri.triangles(), [[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    np.testing.assert_array_equal(tri.uvs[3:6], mesh.uvs[[0, 2, 3]])


def test_per_vertex_texcoords_and_colours_without_index(tmp_path):
    text = """#VRML V2.0 utf8
Shape { geometry IndexedFaceSet {
  coord Coordinate { point [ 0 0 0 1 0 0 0 1 0 1 1 1 ] }
  coordIndex [ 0 1 2 -1 1 3 2 ]
  texCoord TextureCoordinate { point [ 0 0 1 0 0 1 1 1 ] }
  color Color { color [ 1 0 0, 0 1 0, 0 0 1, 0.5 0.25 0.125 ] }
} }
"""
    mesh = read_mesh(write(tmp_path, "pv.wrl", text))
    np.testing.assert_array_equal(mesh.face_offsets, [0, 3, 6])
    np.testing.assert_array_equal(mesh.uvs, np.float32([[0, 0], [1, 0], [0, 1], [1, 0], [1, 1], [0, 1]]))
    assert mesh.colors.dtype == np.float32 and mesh.colors.shape == (4, 3)
    np.testing.assert_array_equal(mesh.colors, np.float32([[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0.25, 0.125]]))
    # colours survive triangulation and cropping
    assert read_mesh(write(tmp_path, "pv2.wrl", text), triangulate=True).colors.shape == (4, 3)
    np.testing.assert_array_equal(mesh.crop_prefix(3).colors, mesh.colors[:3])


def test_colour_index_and_per_face_colours(tmp_path):
    text = """#VRML V2.0 utf8
Shape { geometry IndexedFaceSet {
  color Color { color [ 0.1 0.2 0.3, 0.4 0.5 0.6 ] }
  colorIndex [ 1 0 1 -1 ]
  coordIndex [ 2 1 0 -1 ]
  coord Coordinate { point [ 0 0 0 1 0 0 0 1 0 ] }
} }
"""
    mesh = read_mesh(write(tmp_path, "ci.wrl", text))
    np.testing.assert_array_equal(mesh.face_indices, [2, 1, 0])
    np.testing.assert_array_equal(mesh.colors, np.float32([[0.4, 0.5, 0.6], [0.1, 0.2, 0.3], [0.4, 0.5, 0.6]]))
    per_face = text.replace("colorIndex [ 1 0 1 -1 ]", "colorPerVertex FALSE colorIndex [ 1 ]")
    assert read_mesh(write(tmp_path, "pf.wrl", per_face)).colors is None


def test_two_shapes_def_use_comments_commas(tmp_path):
    text = """#VRML V2.0 utf8 # header comment
WorldInfo { title "two # shapes" info [ "a", "b" ] }
NavigationInfo { type [ "EXAMINE" , "ANY" ] }
Group { children [ # a comment, with a [ bracket
  Shape { geometry IndexedFaceSet {
    coord DEF Pts Coordinate { point [ 0 0 0, 1 0 0, 0 1 0, ] }   # trailing comma
    coordIndex [ 0, 1, 2 ]  # no final -1
    texCoord DEF UV TextureCoordinate { point [ 0 0, 1 0, 0 1 ] }
  } },
  DEF Second Shape {
    appearance Appearance { material Material { diffuseColor 1 0 0 } }
    geometry IndexedFaceSet {
      coord USE Pts
      coordIndex [ 2,1,0,-1,,-1 ]
      texCoord USE UV
    }
  }
] }
ROUTE A.b TO C.d
"""
    mesh = read_mesh(write(tmp_path, "two.wrl", text))
    np.testing.assert_array_equal(mesh.vertices, [[0, 0, 0], [1, 0, 0], [0, 1, 0]] * 2)
    np.testing.assert_array_equal(mesh.face_indices, [0, 1, 2, 5, 4, 3])
    np.testing.assert_array_equal(mesh.face_offsets, [0, 3, 6])
    np.testing.assert_array_equal(mesh.uvs, np.float32([[0, 0], [1, 0], [0, 1], [0, 1], [1, 0], [0, 0]]))
    # a shape without texCoord: no UVs for the whole mesh
    no_uv = read_mesh(write(tmp_path, "two_no_uv.wrl", text.replace("texCoord USE UV", "")))
    assert no_uv.uvs is None and no_uv.n_faces == 2


def test_transform(tmp_path):
    text = """#VRML V2.0 utf8
Transform {
  children [
    Transform { scale 2 3 4 children Shape { geometry IndexedFaceSet {
      coord Coordinate { point [ 1 0 0, 0 1 0, 0 0 1 ] } coordIndex [ 0 1 2 -1 ] } } }
  ]
  rotation 0 0 1 1.5707963267948966
  translation 10 20 30
}
Transform { translation 1 1 1 center 5 5 5 rotation 1 0 0 3.141592653589793 }
Transform { translation 1 2 3 rotation 0 0 0 0 center 1 1 1 scale 2 2 2 children [ Shape { geometry IndexedFaceSet {
      coord Coordinate { point [ 0 0 0, 1 0 0, 0 1 0 ] } coordIndex [ 0 1 2 ] } } ] }
"""
    mesh = read_mesh(write(tmp_path, "tr.wrl", text))
    # inner scale, then rotation by 90 degrees about z, then translation
    expected = [[10, 22, 30], [7, 20, 30], [10, 20, 34],
                # scale 2 about centre (1 1 1), then translation (1 2 3)
                [0, 1, 2], [2, 1, 2], [0, 3, 2]]
    np.testing.assert_allclose(mesh.vertices, expected, atol=1e-12)
    np.testing.assert_array_equal(mesh.face_indices, [0, 1, 2, 3, 4, 5])


def ict_face_area_as_vrml(mesh: Mesh) -> str:
    sizes = mesh.face_sizes()
    rows = np.split(mesh.face_indices, mesh.face_offsets[1:-1])
    coord_index = "\n".join(" ".join(map(str, r)) + " -1," for r in rows)
    # UV index = the corner number: per-corner UVs written as they are
    corner = np.arange(mesh.face_indices.size)
    tex_index = "\n".join(" ".join(map(str, r)) + " -1" for r in np.split(corner, mesh.face_offsets[1:-1]))
    assert len(rows) == sizes.size
    points = "\n".join(f"{x!r} {y!r} {z!r}," for x, y, z in mesh.vertices.tolist())
    uvs = "\n".join(f"{u!r} {v!r}" for u, v in mesh.uvs.astype(np.float64).tolist())
    return (f"#VRML V2.0 utf8\n\nTransform {{ children [ Shape {{\n"
            f"  appearance Appearance {{ texture ImageTexture {{ url \"F0001_NE00WH_F3D.bmp\" }} }}\n"
            f"  geometry IndexedFaceSet {{\n    creaseAngle 1.0\n"
            f"    coord Coordinate {{ point [\n{points}\n] }}\n"
            f"    coordIndex [\n{coord_index}\n]\n"
            f"    texCoord TextureCoordinate {{ point [\n{uvs}\n] }}\n"
            f"    texCoordIndex [\n{tex_index}\n]\n  }}\n}} ] }}\n")


def test_ict_face_area_round_trip(ict_path, tmp_path):
    face = read_mesh(os.path.join(ict_path, "FaceXModel", "generic_neutral_mesh.obj")).crop_prefix(9409)
    path = write(tmp_path, "F0001_NE00WH_F3D.wrl", ict_face_area_as_vrml(face))
    back = read_mesh(path)
    np.testing.assert_array_equal(back.vertices, face.vertices)
    np.testing.assert_array_equal(back.face_indices, face.face_indices)
    np.testing.assert_array_equal(back.face_offsets, face.face_offsets)
    np.testing.assert_array_equal(back.uvs, face.uvs)
    assert back.colors is None and back.source == path


GOOD = """#VRML V2.0 utf8
Shape { geometry IndexedFaceSet {
  coord Coordinate { point [ 0 0 0, 1 0 0, 0 1 0, 1 1 0 ] }
  coordIndex [ 0 1 2 -1 1 3 2 -1 ]
  texCoord TextureCoordinate { point [ 0 0, 1 0, 0 1 ] }
  texCoordIndex [ 0 1 2 -1 1 2 0 -1 ]
} }
"""

BAD = [
    ("no_header", GOOD.replace("#VRML V2.0 utf8\n", ""), "not a VRML 2.0 file"),
    ("vrml1", GOOD.replace("#VRML V2.0 utf8", "#VRML V1.0 ascii"), "only VRML 2.0"),
    ("out_of_range", GOOD.replace("1 3 2 -1 ]", "1 4 2 -1 ]"), "line 4: coordIndex refers to point 4 of 4"),
    ("negative", GOOD.replace("1 3 2 -1 ]", "1 -3 2 -1 ]"), "line 4: expected an index"),
    ("two_corners", GOOD.replace("0 1 2 -1 1 3", "0 1 -1 1 3"), "face 0 .* 2 corners"),
    ("nan", GOOD.replace("1 0 0,", "nan 0 0,"), "line 3: point has a non-finite value 'nan'"),
    ("word", GOOD.replace("1 0 0,", "1 zero 0,"), "line 3: expected a number in point, found 'zero'"),
    ("not_multiple", GOOD.replace("1 1 0 ]", "1 1 ]"), "point has 11 numbers"),
    ("truncated", GOOD[: GOOD.index("texCoord TextureCoordinate")], "truncated"),
    ("truncated_list", GOOD[: GOOD.index("1 3 2")], "truncated"),
    ("extra_close", GOOD + "}\n", "'}' without a matching"),
    ("mismatched", GOOD.replace("coordIndex [ 0 1 2 -1 1 3 2 -1 ]", "coordIndex [ 0 1 2 -1 1 3 2 -1 }"), "line 4"),
    ("tex_layout", GOOD.replace("1 2 0 -1 ]", "1 2 0 2 -1 ]"),
     "texCoordIndex face 1 has 4 corners but coordIndex has 3"),
    ("tex_faces", GOOD.replace("1 2 0 -1 ]", "]"), "texCoordIndex has 1 faces but coordIndex has 2"),
    ("tex_range", GOOD.replace("1 2 0 -1 ]", "1 2 3 -1 ]"), "texCoordIndex refers to texture coordinate 3 of 3"),
    ("no_ifs", "#VRML V2.0 utf8\nShape { geometry Box { size 1 1 1 } }\n", "no IndexedFaceSet"),
    ("empty", "#VRML V2.0 utf8\n", "no IndexedFaceSet"),
    ("unknown_use", GOOD.replace("coord Coordinate { point [ 0 0 0, 1 0 0, 0 1 0, 1 1 0 ] }", "coord USE Nope"),
     "USE Nope"),
    ("garbage", "#VRML V2.0 utf8\n" + "\x00\xff]]][[{" * 10, "line 2"),
]


@pytest.mark.parametrize("name,text,message", BAD, ids=[b[0] for b in BAD])
def test_malformed_files_name_the_file(tmp_path, name, text, message):
    path = write(tmp_path, name + ".wrl", text)
    with pytest.raises(ValueError, match=message) as err:
        read_mesh(path)
    assert path in str(err.value)


def test_good_reference_crlf_bom_and_missing_file(tmp_path):
    mesh = read_mesh(write(tmp_path, "good.VRML", GOOD))
    crlf = tmp_path / "crlf.wrl"
    crlf.write_bytes(b"\xef\xbb\xbf" + GOOD.replace("\n", "\r\n").encode())
    other = read_mesh(str(crlf))
    np.testing.assert_array_equal(other.vertices, mesh.vertices)
    np.testing.assert_array_equal(other.uvs, mesh.uvs)
    with pytest.raises(ValueError, match="line 4: coordIndex refers to point 4 of 4"):
        crlf.write_bytes(GOOD.replace("1 3 2 -1 ]", "1 4 2 -1 ]").replace("\n", "\r\n").encode())
        read_mesh(str(crlf))
    np.testing.assert_array_equal(mesh.face_indices, [0, 1, 2, 1, 3, 2])
    np.testing.assert_array_equal(mesh.uvs, np.float32([[0, 0], [1, 0], [0, 1], [1, 0], [0, 1], [0, 0]]))
    with pytest.raises(FileNotFoundError):
        read_mesh(str(tmp_path / "missing.wrl"))
