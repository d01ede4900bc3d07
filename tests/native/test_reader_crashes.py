"""Issue 13's mesh-file reproducers (F1-F4, F10): files of a few bytes that aborted, crashed,
hung or ate memory inside OpenMesh. Each is read in a child process with a timeout, so that a
crash or a hang fails its test instead of taking pytest down; the child reports the exception
and how much its peak memory grew while reading.
"""
import json
import os
import struct
import subprocess
import sys
import textwrap

import pytest

from facetensor.io.mesh import read_mesh

from .test_bad_files import FUZZ, OBJ, OFF, ply_binary, ply_header, stl_binary, write

ADDON = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", "addon"))

READ = textwrap.dedent("""
    import json, resource, sys
    from facetensor.io.mesh import read_mesh
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    try:
        mesh = read_mesh(sys.argv[1])
        result = {"read": [mesh.n_vertices, mesh.n_faces]}
    except Exception as e:
        result = {"error": type(e).__name__, "bases": [c.__name__ for c in type(e).__mro__], "message": str(e)}
    result["grew_kb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    print(json.dumps(result))
""")


def read_in_child(path, timeout=60):
    run = subprocess.run([sys.executable, "-c", READ, path], capture_output=True, text=True, timeout=timeout,
                         env={**os.environ, "PYTHONPATH": ADDON})
    assert run.returncode == 0, f"the child died with {run.returncode}: {run.stderr[-2000:]}"
    return json.loads(run.stdout.strip().splitlines()[-1])


def expect_clean_error(path, *fragments, max_growth_mb=64):
    result = read_in_child(path)
    assert "error" in result, f"{path} was read: {result}"
    assert "ValueError" in result["bases"] or "OSError" in result["bases"], result
    assert os.path.basename(path) in result["message"], result
    for fragment in fragments:
        assert fragment in result["message"], result
    assert result["grew_kb"] < max_growth_mb * 1024, result
    return result["message"]


# (name, the whole file, fragments of the message)
REPRODUCERS = [
    # F1: OpenMesh's OBJ reader asserted (SIGABRT) on a corner without a vertex.
    ("F1_slash.obj", "f /1\n", ["line 1", "not a vertex number"]),
    ("F1_slash_after_vertices.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf /1 /2 /3\n", ["line 4"]),
    ("F1_empty_vertex.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2 /3\n", ["line 4"]),
    ("F1_garbage_corner.obj", OBJ + "f 1 2 x\n", ["line 7"]),
    ("F1_too_many_parts.obj", OBJ + "f 1/1/1/1 2 3\n", ["line 7"]),
    ("F1_huge_index.obj", OBJ + "f 1 2 99999999999999999999\n", ["line 7"]),
    ("F1_negative_before_start.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", ["line 4", "-4"]),
    ("F1_texcoord_out_of_range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n",
     ["refers to texture coordinate 2", "the file has 1"]),
    ("F1_some_corners_textured.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2 3\n", ["some of the face's corners"]),
    # F2: an OFF of only comments or blank lines crashed check_off (SIGSEGV).
    ("F2_comment.off", "#OFF\n", ["OFF keyword '#OFF'"]),
    ("F2_keyword_then_comments.off", "OFF\n# nothing\n\n   \n# more\n", ["ends before its counts"]),
    ("F2_comments_and_blanks.off", "\n\n# a\n\n", ["not an OFF file"]),
    # F3: a binary OFF claiming 2^31-1 faces hung in OpenMesh.
    ("F3_binary_faces.off", b"OFF BINARY\n" + struct.pack("<3i", 3, 2**31 - 1, 0) + struct.pack("<9f", *range(9))
     + struct.pack("<4i", 3, 0, 1, 2) + b"\0" * 4, ["2147483647 faces", "can hold"]),
    ("F3_binary_vertices.off", b"OFF BINARY\n" + struct.pack("<3I", 2**32 - 1, 1, 0) + b"\0" * 40,
     ["4294967295 vertices"]),
    ("F3_binary_corners.off", b"OFF BINARY\n" + struct.pack("<3i", 3, 1, 0) + struct.pack("<9f", *range(9))
     + struct.pack("<4I", 2**31, 0, 1, 2), ["binary face 0", "2147483648 corners"]),
    ("F3_binary_index.off", b"OFF BINARY\n" + struct.pack("<3i", 3, 1, 0) + struct.pack("<9f", *range(9))
     + struct.pack("<4i", 3, 0, 1, 7), ["refers to vertex 7"]),
    ("F3_binary_nan.off", b"OFF BINARY\n" + struct.pack("<3i", 3, 1, 0)
     + struct.pack("<9f", 0, float("nan"), *range(7)) + struct.pack("<4i", 3, 0, 1, 2), ["non-finite"]),
    ("F3_binary_short.off", b"OFF BINARY\n\0\0", ["ends before its counts"]),
    # F4: propertyless PLY elements: no bytes per element, so no size bound on the count.
    ("F4_propertyless.ply", "ply\nformat ascii 1.0\nelement vertex 999999999999999999\nend_header\n",
     ["999999999999999999 vertex elements", "no properties"]),
    ("F4_72_bytes.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 100000000\nend_header\n",
     ["100000000 vertex elements", "no properties"]),
    ("F4_other_element.ply", ply_header().replace("end_header", "element flag 999999999999999999\nend_header")
     + "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n", ["flag elements"]),
    ("F4_two_vertex_elements.ply", ply_header().replace("element face", "element vertex 1\nproperty float x\n"
                                                        "property float y\nproperty float z\nelement face")
     + "0 0 0\n" * 5 + "3 0 1 2\n3 1 3 2\n", ["a second element of this name"]),
    ("F4_no_z.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n",
     ["no 'z' property"]),
    ("F4_float_list_count.ply", ply_header().replace("list uchar int", "list float int") + "0 0 0\n" * 4,
     ["not an integer"]),
    ("F4_binary_huge_list.ply", ply_header("binary_little_endian").replace("list uchar", "list uint").encode()
     + struct.pack("<12f", *range(12)) + struct.pack("<I", 2**32 - 1) + b"\0" * 24,
     ["face 0 has a list", "4294967295 values"]),
    ("F4_binary_trailing.ply", ply_binary() + b"\0" * 5, ["5 bytes after the elements"]),
    # F10: counts on the keyword line: OpenMesh read them as vertices, or uninitialised.
    ("F10_stoff.off", "STOFF 0 00", ["no vertices"]),
    ("F10_counts_only.off", "OFF 1 1", ["1 vertices and 1 faces", "can hold"]),
    ("F10_counts_then_short.off", "OFF 2 0 0\n0 0 0\n", ["ends after 1 of the 2 vertices"]),
    ("F10_4off.off", "4OFF\n1 0 0\n0 0 0 1\n", ["4OFF and nOFF"]),
]


@pytest.mark.parametrize("name,data,fragments", REPRODUCERS, ids=[r[0] for r in REPRODUCERS])
def test_reproducer_fails_cleanly_in_a_child(tmp_path, name, data, fragments):
    expect_clean_error(write(tmp_path, name, data), *fragments)


def test_off_with_counts_on_the_keyword_line_is_read(tmp_path):
    """F10: the valid `OFF 4 2 0` + data file was refused with "the file has no vertices"."""
    for name, data in [("same_line.off", OFF.replace("OFF\n4 2 0\n", "OFF 4 2 0\n")),
                       ("same_line_comment.off", OFF.replace("OFF\n4 2 0\n", "OFF 4 2 0 # counts\n")),
                       ("own_line.off", OFF)]:
        mesh = read_mesh(write(tmp_path, name, data))
        assert (mesh.n_vertices, mesh.n_faces) == (4, 2), name
        assert mesh.triangles().tolist() == [[0, 1, 2], [1, 3, 2]], name
        assert mesh.vertices[3].tolist() == [1, 1, 0], name


def test_off_variants_and_binary_off_are_read(tmp_path):
    body = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)]
    noff = "NOFF\n4 2 0\n" + "".join(f"{x} {y} {z} 0 0 1\n" for x, y, z in body) + "3 0 1 2\n3 1 3 2 255 0 0\n"
    stoff = "STOFF\n4 2 0\n" + "".join(f"{x} {y} {z} 0.5 0.5\n" for x, y, z in body) + "3 0 1 2\n3 1 3 2\n"
    binary = (b"OFF BINARY\n" + struct.pack("<3i", 4, 2, 0) + struct.pack("<12f", *sum(body, ()))
              + struct.pack("<4i", 3, 0, 1, 2) + struct.pack("<4i", 3, 1, 3, 2))
    for name, data in [("n.off", noff), ("st.off", stoff), ("binary.off", binary)]:
        mesh = read_mesh(write(tmp_path, name, data))
        assert mesh.triangles().tolist() == [[0, 1, 2], [1, 3, 2]], name
        assert mesh.vertices.tolist() == [list(map(float, v)) for v in body], name


def test_obj_negative_and_textured_corners_are_read(tmp_path):
    data = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\n"
            "f 1/1/1 2/2/1 3/3/1\nf -3/-3 -1/-1 -2/-2\nmtllib /dev/zero\nusemtl none\n")
    mesh = read_mesh(write(tmp_path, "neg.obj", data))
    assert mesh.triangles().tolist() == [[0, 1, 2], [1, 3, 2]]
    assert mesh.uvs.tolist() == [[0, 0], [1, 0], [0, 1], [1, 0], [1, 1], [0, 1]]
    # empty normal and texture parts, tabs and CRLF line ends, as some exporters write them
    mesh = read_mesh(write(tmp_path, "empty_parts.obj", "v 0 0 0\r\nv\t1 0 0\r\n  v 0 1 0\r\nf 1// 2/ 3//\r\n"))
    assert mesh.triangles().tolist() == [[0, 1, 2]] and mesh.uvs is None


def test_big_endian_binary_ply_is_checked_and_read(tmp_path):
    header = ply_header("binary_big_endian").encode()
    body = (struct.pack(">12f", 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0) + bytes([3]) + struct.pack(">3i", 0, 1, 2)
            + bytes([3]) + struct.pack(">3i", 1, 3, 2))
    mesh = read_mesh(write(tmp_path, "be.ply", header + body))
    assert mesh.triangles().tolist() == [[0, 1, 2], [1, 3, 2]]
    bad = body[:-4] + struct.pack(">i", 4)
    expect_clean_error(write(tmp_path, "be_range.ply", header + bad), "face 1 refers to vertex 4")


def test_out_of_memory_names_the_file(tmp_path):
    """Under a memory cap, a large valid file fails with an OSError naming it, not a bare
    MemoryError: std::bad_alloc."""
    if "asan" in os.environ.get("LD_PRELOAD", ""):  # make test-sanitize
        pytest.skip("an address-space cap and AddressSanitizer's shadow memory do not mix")
    path = tmp_path / "large.obj"
    with open(path, "w") as f:
        f.write("v 0.5 0.25 0.125\n" * 4_000_000)  # 68 MB, read as text and as 12 M doubles
        f.write("f 1 2 3\n")
    script = textwrap.dedent("""
        import resource, sys
        from facetensor.io.mesh import read_mesh
        size = int(open("/proc/self/statm").read().split()[0]) * resource.getpagesize()
        resource.setrlimit(resource.RLIMIT_AS, (size + 40 * 2**20, resource.RLIM_INFINITY))
        try:
            read_mesh(sys.argv[1])
        except OSError as e:
            print("OSError", e)
        except BaseException as e:
            print("other", type(e).__name__, e)
    """)
    run = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": ADDON, "OPENBLAS_NUM_THREADS": "1"})
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.startswith("OSError") and "large.obj" in run.stdout and "memory" in run.stdout, run.stdout


def test_damaged_files_of_every_reader_never_crash(tmp_path):
    """Seeded mutations of small valid files of every format and variant the readers take,
    in a child process: only ValueError/OSError naming the file may come out."""
    good = tmp_path / "good"
    good.mkdir()
    body = [0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0]
    files = [
        ("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1/1 2/2/1 3/3/1\nf -3 -1 -2\n"),
        ("a.off", OFF.replace("OFF\n4 2 0\n", "OFF 4 2 0\n")),
        ("b.off", b"OFF BINARY\n" + struct.pack("<3i", 4, 2, 0) + struct.pack("<12f", *body)
         + struct.pack("<8i", 3, 0, 1, 2, 3, 1, 3, 2)),
        ("c.off", "NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2 255 0 0\n"),
        ("a.ply", ply_binary()),
        ("b.ply", ply_header("binary_big_endian").encode() + struct.pack(">12f", *body) + bytes([3])
         + struct.pack(">3i", 0, 1, 2) + bytes([3]) + struct.pack(">3i", 1, 3, 2)),
        ("a.stl", stl_binary()),
    ]
    for name, data in files:
        write(good, name, data)
    run = subprocess.run([sys.executable, "-c", FUZZ, str(good), "13", "1500"], capture_output=True, text=True,
                         timeout=180, env={**os.environ, "PYTHONPATH": ADDON})
    assert run.returncode == 0 and run.stdout.strip() == "ok", (run.returncode, run.stdout[-500:], run.stderr[-2000:])
