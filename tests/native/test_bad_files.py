"""Bad mesh and landmark files never crash, hang or eat memory: each read ends in a
ValueError/OSError that names the file and says what is wrong.

Files are generated in tmp_path. Reads run in-process; one test reads many
randomly damaged files in a subprocess, so that a segfault would fail that test
instead of killing pytest.
"""
import os
import struct
import subprocess
import sys
import textwrap

import pytest

from facetensor.io import landmarks as lm
from facetensor.io.mesh import read_mesh

OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n"
OFF = "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n"
STL = ("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
       "endloop\nendfacet\nendsolid t\n")
WRL = ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coord Coordinate { point [ 0 0 0, 1 0 0, 0 1 0 ] }"
       " coordIndex [ 0 1 2 -1 ] } }\n")
PLY_BODY = "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n"


def ply_header(fmt="ascii", nv=4, nf=2, version="1.0"):
    return (f"ply\nformat {fmt} {version}\nelement vertex {nv}\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {nf}\nproperty list uchar int vertex_indices\nend_header\n")


def ply_ascii(nv=4, nf=2, body=PLY_BODY):
    return ply_header("ascii", nv, nf) + body


def ply_binary(nv=4, nf=2, cut=0, coords=(0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0)):
    data = (ply_header("binary_little_endian", nv, nf).encode() + struct.pack("<12f", *coords)
            + bytes([3]) + struct.pack("<3i", 0, 1, 2) + bytes([3]) + struct.pack("<3i", 1, 3, 2))
    return data[:len(data) - cut] if cut else data


def stl_binary(count=1, triangles=1, corner=(1.0, 0.0, 0.0)):
    tri = struct.pack("<12f", 0, 0, 1, 0, 0, 0, *corner, 0, 1, 0) + b"\0\0"
    return b"\0" * 80 + struct.pack("<I", count) + tri * triangles


def write(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return str(path)


def expect_error(path, *fragments, reader=read_mesh, error=ValueError):
    with pytest.raises(error) as info:
        reader(path)
    message = str(info.value)
    assert os.path.basename(path) in message, message
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_good_files_read(tmp_path):
    """The references the bad cases are made from are themselves fine."""
    for name, data, nv, nf in [("a.obj", OBJ, 4, 2), ("a.off", OFF, 4, 2), ("a.stl", STL, 3, 1),
                               ("b.stl", stl_binary(), 3, 1), ("a.wrl", WRL, 3, 1),
                               ("a.ply", ply_ascii(), 4, 2), ("b.ply", ply_binary(), 4, 2)]:
        mesh = read_mesh(write(tmp_path, name, data))
        assert (mesh.n_vertices, mesh.n_faces) == (nv, nf), name


BAD = [
    # truncated
    ("trunc.obj", OBJ[:-3], ["line 6", "not a face"]),
    ("trunc_vertex.obj", "v 0 0 0\nv 1 0 0\nv 0 1", ["line 3", "not a vertex of three finite numbers"]),
    ("trunc_ascii.ply", ply_ascii()[:-8], ["the file ends in face 1 of the 2"]),
    ("trunc_header.ply", ply_ascii()[:40], ["no end_header"]),
    ("trunc_binary.ply", ply_binary(cut=10), ["face 1 has a list", "truncated"]),
    ("trunc_binary2.ply", ply_binary(cut=40), ["4 vertex elements", "truncated"]),
    ("trunc.off", OFF[:-10], ["line 7", "face 0"]),
    ("trunc.stl", STL[:60], ["line 5", "not a vertex"]),
    ("trunc_end.stl", STL[:STL.index("endsolid")], ["without 'endsolid'"]),
    ("trunc_binary.stl", stl_binary()[:-20], ["1 triangles", "134 bytes", "the file has 114"]),
    ("trunc.wrl", WRL[:70], ["never closed"]),
    # wrong counts in headers
    ("vcount.ply", ply_ascii(nv=40), ["40 vertex elements", "wrong counts"]),
    ("fcount.ply", ply_ascii(nf=20), ["face 2 of the 20"]),
    ("fcount_small.ply", ply_ascii(nf=1), ["more data after the elements"]),
    ("vcount_binary.ply", ply_binary(nv=400000), ["400000 vertex elements"]),
    ("fcount_binary.ply", ply_binary(nf=1000), ["1000 face elements"]),
    ("huge_count.ply", ply_binary(nv=2**31 - 1), ["2147483647 vertex elements"]),
    ("huge_count_ascii.ply", ply_ascii(nv=4 * 10**9), ["4000000000 vertex elements"]),
    ("negative_count.ply", ply_ascii(nv=-4), ["not a whole number >= 0"]),
    ("bad_version.ply", ply_header(version="1.1e4000") + PLY_BODY, ["format"]),
    ("bad_format.ply", ply_header(fmt="text") + PLY_BODY, ["format is 'text'"]),
    ("bad_header_line.ply", ply_ascii().replace("element face", "elephant face"), ["not a PLY header line"]),
    ("vcount.off", OFF.replace("4 2 0", "40 2 0"), ["40 vertices", "can hold"]),
    ("vcount_fits.off", OFF.replace("4 2 0", "5 2 0"), ["1 of the 2 faces"]),
    ("fcount.off", OFF.replace("4 2 0", "4 20 0"), ["20 faces", "can hold"]),
    ("fcount_fits.off", OFF.replace("4 2 0", "4 3 0"), ["2 of the 3 faces"]),
    ("fcount_small.off", OFF.replace("4 2 0", "4 1 0"), ["more lines than"]),
    ("huge.off", OFF.replace("4 2 0", "4000000000 2 0"), ["4000000000 vertices"]),
    ("negative.off", OFF.replace("4 2 0", "-4 2 0"), ["not whole numbers >= 0"]),
    ("count.stl", stl_binary(count=1000), ["1000 triangles"]),
    ("huge.stl", stl_binary(count=2**32 - 1), ["4294967295 triangles"]),
    # NaN and Inf coordinates
    ("nan.obj", OBJ.replace("v 1 0 0", "v nan 0 0"), ["line 2", "finite"]),
    ("inf.obj", OBJ.replace("v 1 0 0", "v inf 0 0"), ["line 2", "finite"]),
    ("nan.ply", ply_ascii(body=PLY_BODY.replace("1 0 0", "nan 0 0", 1)), ["vertex 1", "non-finite", "'nan'"]),
    ("inf.ply", ply_ascii(body=PLY_BODY.replace("1 0 0", "1 -inf 0", 1)), ["vertex 1", "non-finite"]),
    ("nan_binary.ply", ply_binary(coords=(0, 0, 0, float("nan"), 0, 0, 0, 1, 0, 1, 1, 0)), ["vertex 1", "non-finite"]),
    ("nan.off", OFF.replace("1 0 0\n", "nan 0 0\n"), ["vertex 1", "non-finite"]),
    ("inf.off", OFF.replace("1 0 0\n", "1 0 inf\n"), ["vertex 1", "non-finite"]),
    ("nan.stl", STL.replace("vertex 1 0 0", "vertex nan 0 0"), ["line 5", "non-finite"]),
    ("nan_binary.stl", stl_binary(corner=(float("nan"), 0, 0)), ["triangle 0", "non-finite"]),
    ("inf_binary.stl", stl_binary(corner=(float("inf"), 0, 0)), ["triangle 0", "non-finite"]),
    ("nan.wrl", WRL.replace("1 0 0,", "nan 0 0,"), ["non-finite"]),
    # face indices out of range (OBJ counts from 1, PLY/OFF from 0)
    ("range.obj", OBJ.replace("f 2 4 3", "f 2 9 3"), ["refers to vertex 9", "4 vertices"]),
    ("zero.obj", OBJ.replace("f 2 4 3", "f 2 0 3"), ["refers to vertex 0"]),
    ("range.ply", ply_ascii(body=PLY_BODY.replace("3 1 3 2", "3 1 9 2")), ["face 1 refers to vertex 9", "0 to 3"]),
    ("negative.ply", ply_ascii(body=PLY_BODY.replace("3 1 3 2", "3 1 -1 2")), ["face 1 refers to vertex -1"]),
    ("range_binary.ply", ply_binary()[:-8] + struct.pack("<2i", 9, 2), ["refers to vertex 9"]),
    ("range.off", OFF.replace("3 1 3 2", "3 1 7 2"), ["face 1 refers to vertex '7'", "0 to 3"]),
    ("range.wrl", WRL.replace("0 1 2 -1", "0 1 5 -1"), ["refers to point 5 of 3"]),
    # empty files and meshes with a header only
    ("empty.obj", "", ["the file is empty"]),
    ("empty.ply", "", ["the file is empty"]),
    ("empty.off", "", ["the file is empty"]),
    ("empty.stl", "", ["the file is empty"]),
    ("empty.wrl", "", ["not a VRML 2.0 file"]),
    ("header_only.ply", ply_ascii(0, 0, ""), ["no vertices"]),
    ("header_only.off", "OFF\n0 0 0\n", ["no vertices"]),
    ("header_only.stl", "solid t\nendsolid t\n", ["no vertices"]),
    ("header_only_binary.stl", stl_binary(0, 0), ["no vertices"]),
    ("header_only.wrl", "#VRML V2.0 utf8\n", ["no IndexedFaceSet"]),
    ("comments_only.obj", "# nothing\n", ["no vertices"]),
]


@pytest.mark.parametrize("name,data,fragments", BAD, ids=[b[0] for b in BAD])
def test_bad_mesh_file_names_file_and_problem(tmp_path, name, data, fragments):
    expect_error(write(tmp_path, name, data), *fragments)


@pytest.mark.parametrize("ext", [".obj", ".ply", ".off", ".stl", ".wrl"])
def test_binary_garbage(tmp_path, ext):
    data = bytearray(os.urandom(2**20))
    data[:2] = b"\x00\xff"  # certain to be neither text nor a header
    message = expect_error(write(tmp_path, "garbage" + ext, bytes(data)))
    message.encode("utf-8")  # bytes of the file quoted in the message are escaped


@pytest.mark.parametrize("ext", [".obj", ".ply", ".off", ".stl", ".wrl", ".vrml"])
def test_gigabytes_of_zeros_fail_fast(tmp_path, ext):
    """A 3 GB sparse file of zero bytes: no scan to its end, no 3 GB line in memory."""
    path = tmp_path / ("zeros" + ext)
    with open(path, "wb") as f:
        f.truncate(3 * 2**30)
    try:
        expect_error(str(path), "zero" if ext in (".obj", ".off", ".stl") else "")
    finally:
        path.unlink()


def test_folder_and_missing_file(tmp_path):
    expect_error(str(tmp_path / "missing.ply"), "no such file", error=FileNotFoundError)
    (tmp_path / "dir.obj").mkdir()
    expect_error(str(tmp_path / "dir.obj"), "folder", error=OSError)


# --- non-manifold input is legal and is read exactly as the file says -------------

NM_VERTICES = "0 0 0\n1 0 0\n0 1 0\n0 -1 0\n0 0 1\n"


@pytest.mark.parametrize("name,data", [
    ("edge3.obj", "v " + NM_VERTICES.replace("\n", "\nv ")[:-2] + "f 1 2 3\nf 2 1 4\nf 1 2 5\n"),
    ("edge3.ply", ply_ascii(5, 3, NM_VERTICES + "3 0 1 2\n3 1 0 3\n3 0 1 4\n")),
    ("edge3.off", "OFF\n5 3 0\n" + NM_VERTICES + "3 0 1 2\n3 1 0 3\n3 0 1 4\n"),
    ("edge3.wrl", "#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coord Coordinate { point [ "
                  + NM_VERTICES.replace("\n", ", ") + "] } coordIndex [ 0 1 2 -1 1 0 3 -1 0 1 4 -1 ] } }\n"),
])
def test_edge_shared_by_three_triangles_keeps_every_face(tmp_path, name, data):
    """OpenMesh's own mesh kernel would drop or split such faces; read_mesh feeds an
    array importer and keeps all three, with the file's vertex order."""
    mesh = read_mesh(write(tmp_path, name, data))
    assert mesh.n_vertices == 5 and mesh.n_faces == 3
    assert mesh.triangles().tolist() == [[0, 1, 2], [1, 0, 3], [0, 1, 4]]


def test_bow_tie_vertex_keeps_both_faces(tmp_path):
    mesh = read_mesh(write(tmp_path, "bowtie.obj",
                           "v 0 0 0\nv 1 0 0\nv 1 1 0\nv -1 0 0\nv -1 -1 0\nf 1 2 3\nf 1 4 5\n"))
    assert mesh.n_vertices == 5 and mesh.triangles().tolist() == [[0, 1, 2], [0, 3, 4]]


def test_non_manifold_binary_stl_keeps_every_triangle(tmp_path):
    tri = [(0, 0, 0, 1, 0, 0, 0, 1, 0), (1, 0, 0, 0, 0, 0, 0, -1, 0), (0, 0, 0, 1, 0, 0, 0, 0, 1)]
    data = b"\0" * 80 + struct.pack("<I", 3) + b"".join(struct.pack("<12f", 0, 0, 1, *t) + b"\0\0" for t in tri)
    mesh = read_mesh(write(tmp_path, "edge3.stl", data))
    assert mesh.n_faces == 3 and mesh.n_vertices == 5  # STL has no indices: equal corners are merged


def test_stl_triangle_that_openmesh_drops_is_reported(tmp_path):
    """OpenMesh's STL reader drops a triangle whose corners coincide; read_mesh says so."""
    data = STL.replace("vertex 1 0 0", "vertex 0 0 0")
    expect_error(write(tmp_path, "degenerate.stl", data), "1 faces, 0 could be read", "coincide")


# --- landmark readers ---------------------------------------------------------

LANDMARK_READERS = [(".pts", lm.read_pts), (".ljson", lm.read_ljson), (".bnd", lm.read_bnd),
                    (".csv", lm.read_landmarks), (".json", lm.read_landmarks)]


@pytest.mark.parametrize("ext,reader", LANDMARK_READERS, ids=[e for e, _ in LANDMARK_READERS])
def test_landmark_readers_on_garbage_empty_and_zeros(tmp_path, ext, reader):
    expect_error(write(tmp_path, "garbage" + ext, b"\x00" + os.urandom(2**16)), "binary data", reader=reader)
    expect_error(write(tmp_path, "empty" + ext, b""), reader=reader)
    expect_error(str(tmp_path / ("missing" + ext)), "no such", reader=reader, error=FileNotFoundError)
    path = tmp_path / ("zeros" + ext)
    with open(path, "wb") as f:
        f.truncate(3 * 2**30)
    try:
        expect_error(str(path), "too large", reader=reader)
    finally:
        path.unlink()


@pytest.mark.parametrize("name,data,reader,fragment", [
    ("nested.ljson", "[" * 100000, lm.read_ljson, "not valid JSON"),
    ("nested.json", "[" * 100000, lm.read_landmarks, "not valid JSON"),
    ("label.ljson", '{"landmarks": {"points": [[0, 0, 0]]}, "labels": [1]}', lm.read_ljson, "a label is not"),
    ("mask.ljson", '{"landmarks": {"points": [[0, 0, 0]]}, "labels": [{"label": "a", "mask": ["x"]}]}',
     lm.read_ljson, "a label is not"),
    ("ragged.ljson", '{"landmarks": {"points": [[0, 0, 0], [1, 2]]}}', lm.read_ljson, "points"),
    ("short.pts", "version: 1\nn_points: 3\n{\n1 2\n3 4\n", lm.read_pts, "not an iBUG .pts file"),
    ("count.pts", "version: 1\nn_points: 3\n{\n1 2\n3 4\n}\n", lm.read_pts, "says 3 points, the file has 2"),
    ("nan.pts", "version: 1\nn_points: 1\n{\nnan 2\n}\n", lm.read_pts, "NaN"),
    ("short.bnd", "1 2 3\n", lm.read_bnd, "83 points, this one 1"),
    ("nan.bnd", "nan 0 0\n" * 83, lm.read_bnd, "NaN"),
    ("mixed.csv", "1\n2 3 4\n", lm.read_landmarks, "line 2 has 3 values"),
    ("inf.csv", "1 2 3\ninf 0 0\n", lm.read_landmarks, "line 2 has an infinite coordinate"),
])
def test_bad_landmark_files(tmp_path, name, data, reader, fragment):
    expect_error(write(tmp_path, name, data), fragment, reader=reader)


# --- damaged copies of good files, in a subprocess (a crash fails, not kills) ----

FUZZ = textwrap.dedent("""
    import os, random, sys
    from facetensor.io.mesh import read_mesh
    folder, seed, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    goods = sorted(os.path.join(folder, f) for f in os.listdir(folder))
    rng = random.Random(seed)
    snippets = [b"-1", b"999999999999", b"nan", b" ", b"\\n", b"\\0", b"1e400", b"{", b"}", b"[", b"]"]
    for i in range(n):
        good = rng.choice(goods)
        data = bytearray(open(good, "rb").read())
        op = rng.randrange(4)
        if op == 0:
            data = data[:rng.randrange(len(data))]
        elif op == 1:
            for _ in range(rng.randrange(1, 6)):
                data[rng.randrange(len(data))] = rng.randrange(256)
        elif op == 2:
            k = rng.randrange(len(data))
            data[k:k] = rng.choice(snippets)
        else:
            k = rng.randrange(len(data))
            del data[k:k + rng.randrange(1, 10)]
        path = os.path.join(folder, "..", "damaged" + os.path.splitext(good)[1])
        open(path, "wb").write(data)
        try:
            read_mesh(path)
        except (ValueError, OSError) as e:
            if path not in str(e):
                sys.exit(f"case {i} from {good}: message does not name the file: {e}")
        except Exception as e:
            sys.exit(f"case {i} from {good}: {type(e).__name__}: {e}")
    print("ok")
""")


def test_randomly_damaged_files_never_crash(tmp_path):
    good = tmp_path / "good"
    good.mkdir()
    for name, data in [("a.obj", OBJ), ("a.off", OFF), ("a.stl", STL), ("b.stl", stl_binary()), ("a.wrl", WRL),
                       ("a.ply", ply_ascii()), ("b.ply", ply_binary())]:
        write(good, name, data)
    addon = os.path.join(os.path.dirname(__file__), "..", "..", "addon")
    run = subprocess.run([sys.executable, "-c", FUZZ, str(good), "7", "1500"], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "PYTHONPATH": os.path.abspath(addon)})
    assert run.returncode == 0 and run.stdout.strip() == "ok", (run.returncode, run.stdout[-500:], run.stderr[-2000:])
