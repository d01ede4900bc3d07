"""Seed corpora for fuzz/harnesses.py, generated (nothing copied from shared data):

    PYTHONPATH=addon python3 fuzz/make_corpus.py OUT_DIR

OUT_DIR/<target>/ gets small valid files of every format the target reads, and the issue-13
reproducers as regression seeds. Each seed's first byte picks the extension (harnesses.EXTENSIONS).
"""
import io
import json
import os
import struct
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
EXTENSIONS = {  # as in harnesses.py (not imported: that needs atheris)
    "mesh": (".obj", ".off", ".ply", ".stl", ".wrl"),
    "landmarks": (".csv", ".txt", ".json", ".ljson", ".pts"),
    "model": (".npz",),
    "registered_set": (".npz",),
}

TETRA_V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def mesh_seeds():
    v = "".join(f"v {x} {y} {z}\n" for x, y, z in TETRA_V)
    yield ".obj", (v + "vt 0 0\nvt 1 0\nvt 0 1\n" + "".join(f"f {a + 1}/1 {b + 1}/2 {c + 1}/3\n" for a, b, c in TETRA_F)
                   ).encode()
    corners = "".join(f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}\n" for a, b, c in TETRA_F)
    yield ".obj", (v + corners).encode()
    off = "OFF\n4 4 6\n" + "".join(f"{x} {y} {z}\n" for x, y, z in TETRA_V) + "".join(f"3 {a} {b} {c}\n"
                                                                                       for a, b, c in TETRA_F)
    yield ".off", off.encode()
    yield ".off", (b"OFF BINARY\n" + struct.pack(">iii", 4, 4, 6) + struct.pack(">12f", *np.ravel(TETRA_V))
                   + b"".join(struct.pack(">iiiii", 3, a, b, c, 0) for a, b, c in TETRA_F))
    head = ("ply\nformat {}\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 4\nproperty list uchar int vertex_indices\nend_header\n")
    yield ".ply", (head.format("ascii 1.0") + "".join(f"{x} {y} {z}\n" for x, y, z in TETRA_V)
                   + "".join(f"3 {a} {b} {c}\n" for a, b, c in TETRA_F)).encode()
    yield ".ply", (head.format("binary_little_endian 1.0").encode() + struct.pack("<12f", *np.ravel(TETRA_V))
                   + b"".join(struct.pack("<Biii", 3, a, b, c) for a, b, c in TETRA_F))
    stl = "solid t\n" + "".join("facet normal 0 0 0\nouter loop\n" + "".join(
        f"vertex {TETRA_V[i][0]} {TETRA_V[i][1]} {TETRA_V[i][2]}\n" for i in f) + "endloop\nendfacet\n"
        for f in TETRA_F) + "endsolid t\n"
    yield ".stl", stl.encode()
    yield ".stl", (b"\0" * 80 + struct.pack("<I", 4) + b"".join(
        struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *TETRA_V[i]) for i in f) + b"\0\0"
        for f in TETRA_F))
    yield ".wrl", ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coord Coordinate { point [ "
                   + ", ".join(f"{x} {y} {z}" for x, y, z in TETRA_V) + " ] } coordIndex [ "
                   + ", ".join(f"{a}, {b}, {c}, -1" for a, b, c in TETRA_F) + " ] } }\n").encode()
    # issue 13's reproducers (F1, F2, F3, F4, F10)
    yield ".obj", b"f /1\n"
    yield ".off", b"#OFF\n"
    yield ".off", b"OFF BINARY\n" + struct.pack(">iii", 3, 2**31 - 1, 0) + struct.pack(">9f", *range(9))
    yield ".ply", b"ply\nformat ascii 1.0\nelement vertex 999999999999999999\nend_header\n"
    yield ".off", b"STOFF 0 00\n"
    yield ".off", b"OFF 4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 1 3\n"


def landmark_seeds():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(68, 3))
    yield ".csv", "".join(f"{x:.4f},{y:.4f},{z:.4f}\n" for x, y, z in pts).encode()
    yield ".txt", ("# x y z\n" + "".join(f"{x:.4f} {y:.4f} {z:.4f}\n" for x, y, z in pts)).encode()
    yield ".csv", "".join(f"{i}\n" for i in range(68)).encode()
    yield ".json", json.dumps({"vertices": list(range(68))}).encode()
    yield ".json", json.dumps(pts.round(3).tolist()).encode()
    yield ".ljson", json.dumps({"version": 2, "labels": [{"label": "all", "mask": list(range(68))}],
                                "landmarks": {"points": pts.round(3).tolist()}}).encode()
    yield ".ljson", json.dumps({"version": 3, "groups": {"LJSON": {
        "labels": [{"label": "all", "mask": list(range(68))}],
        "landmarks": {"points": [None] + pts[1:].round(3).tolist()}}}}).encode()
    yield ".pts", ("version: 1\nn_points: 68\n{\n" + "".join(f"{x:.2f} {y:.2f}\n" for x, y, _ in pts)
                   + "}\n").encode()
    # issue 13's reproducers (F5, F6)
    yield ".csv", b"inf\n"
    yield ".csv", b"1,2\n3,4\n"
    yield ".csv", b"1e19\n"
    yield ".json", b"[Infinity]"
    yield ".ljson", b'{"labels": 5, "landmarks": {"points": [[0, 0, 0]]}}'
    yield ".pts", b"version: 1\nn_points: " + b"9" * 5000 + b"\n{\n}\n"


def _saved(save) -> bytes:
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "f.npz")
        save(path)
        with open(path, "rb") as fh:
            return fh.read()


def model_seeds():
    from facetensor.model.asm import fit_asm
    from facetensor.model.two_class import fit_two_class
    rng = np.random.default_rng(2)
    faces = rng.normal(size=(12, 10, 3)).astype(np.float32)
    faces[6:] += 0.5
    yield ".npz", _saved(fit_two_class(faces, ["a"] * 6 + ["b"] * 6, ("a", "b"), source="fuzz").save)
    yield ".npz", _saved(fit_asm(faces, energy=0.9, source="fuzz").save)
    buf = io.BytesIO()  # a member whose header claims (10^12, 3) doubles (F7)
    import zipfile
    with zipfile.ZipFile(buf, "w") as z:
        h = io.BytesIO()
        np.lib.format.write_array_header_1_0(h, {"descr": "<f8", "fortran_order": False, "shape": (10**12, 3)})
        z.writestr("mean.npy", h.getvalue() + b"\0" * 64)
    yield ".npz", buf.getvalue()


def registered_set_seeds():
    from facetensor.io.mesh import Mesh
    from facetensor.registration.batch import RegisteredSet
    rng = np.random.default_rng(3)
    mesh = Mesh(rng.normal(size=(5, 3)), np.array([0, 1, 2, 2, 3, 4], np.int32), np.array([0, 3, 6], np.int32))
    s = RegisteredSet(faces=rng.normal(size=(4, 5, 3)).astype(np.float32), files=[f"f{i}.obj" for i in range(4)],
                      subjects=["S1", "S1", "S2", "S2"], expressions=["NE", "HA"] * 2, levels=[0, 4] * 2,
                      residual_mm=np.zeros((4, 5), np.float32), reports=[{}] * 4, failed=[("x.obj", "bad")],
                      template="fuzz", template_mesh=mesh)
    yield ".npz", _saved(s.save)
    s.template_mesh = None
    yield ".npz", _saved(s.save)


SEEDS = {"mesh": mesh_seeds, "landmarks": landmark_seeds, "model": model_seeds,
         "registered_set": registered_set_seeds}


def main(out: str) -> None:
    for target, seeds in SEEDS.items():
        folder = os.path.join(out, target)
        os.makedirs(folder, exist_ok=True)
        for i, (ext, data) in enumerate(seeds()):
            with open(os.path.join(folder, f"seed{i:02d}"), "wb") as fh:
                fh.write(bytes([EXTENSIONS[target].index(ext)]) + data)
        print(f"{folder}: {i + 1} seeds")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "build-fuzz/corpus")
