"""Coverage-guided fuzzing of everything that reads a user's file (atheris, libFuzzer's engine):

    python3 fuzz/harnesses.py TARGET CORPUS_DIR [libFuzzer flags, e.g. -max_total_time=60]

TARGET: mesh (OBJ, OFF, PLY, STL, VRML through facetensor.io.mesh.read_mesh), landmarks
(facetensor.io.landmarks.read_scan_landmarks: CSV, text, JSON, .ljson, .pts), model
(facetensor.model.load_model) or registered_set (RegisteredSet.load). The input's first byte picks
the file's extension, the rest is the whole file. The contract (docs/reliability.md): a reader
returns, or raises facetensor's InputError/FileError naming the file; anything else, a crash, a
hang (-timeout) or unbounded memory (-rss_limit_mb) is a finding, written by libFuzzer as
crash-*/timeout-*/oom-* (reproduce: the same command with the file instead of CORPUS_DIR).
Python code is instrumented (atheris.instrument_imports); the native module is the normal build, so
the C++ readers are exercised but their branches give no coverage feedback.
"""
import os
import sys
import tempfile

import atheris

with atheris.instrument_imports(include=["facetensor"]):
    import numpy as np

    # what the readers import when first called: imported here, so that it is instrumented too
    import facetensor.io.npz  # noqa: F401
    import facetensor.model.asm  # noqa: F401
    import facetensor.model.model_file  # noqa: F401
    import facetensor.model.tensor  # noqa: F401
    import facetensor.model.two_class  # noqa: F401
    from facetensor.errors import FacetensorError
    from facetensor.io.landmarks import read_scan_landmarks
    from facetensor.io.mesh import read_mesh
    from facetensor.model import load_model
    from facetensor.registration.batch import RegisteredSet

EXTENSIONS = {
    "mesh": (".obj", ".off", ".ply", ".stl", ".wrl"),
    "landmarks": (".csv", ".txt", ".json", ".ljson", ".pts"),
    "model": (".npz",),
    "registered_set": (".npz",),
}
SCAN_VERTICES = np.random.default_rng(0).normal(size=(100, 3))  # landmarks given as vertex indices
READERS = {
    "mesh": read_mesh,
    "landmarks": lambda path: read_scan_landmarks(path, SCAN_VERTICES),
    "model": load_model,
    "registered_set": RegisteredSet.load,
}
FOLDER = tempfile.mkdtemp(prefix="facetensor-fuzz-")


def harness(target: str):
    extensions, read = EXTENSIONS[target], READERS[target]

    def one_input(data: bytes) -> None:
        if not data:
            return
        path = os.path.join(FOLDER, "input" + extensions[data[0] % len(extensions)])
        with open(path, "wb") as fh:
            fh.write(data[1:])
        try:
            read(path)
        except FacetensorError as e:  # the contract: the project's own errors, naming the file
            if path not in str(e):
                raise AssertionError(f"the message does not name the file: {e}") from None
    return one_input


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in READERS:
        sys.exit(f"usage: {sys.argv[0]} {{{','.join(READERS)}}} CORPUS_DIR [libFuzzer flags]")
    target = sys.argv.pop(1)
    atheris.Setup(sys.argv, harness(target))
    atheris.Fuzz()
