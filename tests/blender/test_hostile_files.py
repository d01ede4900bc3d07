"""Issue 13: the reproducers that crashed, hung or leaked exceptions (F1-F4, F10 meshes, F6 landmark
files, F7 model files) go through the operators in a CHILD Blender (the same kind as this one: the
binary, or Python with PyPI's bpy), which must exit normally, each operator reporting the error
with the file's name and leaving the scene as it was."""
import json
import os
import struct
import subprocess
import sys
import zipfile

import bpy
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

CHILD = r'''
import json, os, sys
sys.path[:0] = [os.path.join(ROOT, "scripts"), os.path.join(ROOT, "tests", "blender")]
import bpy
from blender_addon_install import install_built
from helpers import snapshot
try:  # installed by the parent, in the same (inherited) user folders
    enabled = bpy.ops.preferences.addon_enable(module=ADDON) == {"FINISHED"}
except RuntimeError:
    enabled = False
if not enabled:
    install_built()
bpy.ops.wm.read_homefile(use_empty=True)
bpy.ops.mesh.primitive_cube_add()  # the active object: a face to add controls to, a scan to register
outcome = {}
for operator, key, path in CASES:
    before = snapshot()
    try:
        getattr(bpy.ops.facetensor, operator)(**{key: path})
        error = None
    except RuntimeError as e:  # an operator's ERROR report
        error = str(e)
    outcome[os.path.basename(path)] = {"error": error, "unchanged": snapshot() == before}
print("OUTCOME " + json.dumps(outcome))
'''


def npy_header(shape) -> bytes:
    import io
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return buf.getvalue()


def hostile_files(folder):
    """name -> (operator, argument): each file whole, as the issue gives it."""
    files = {
        "f1.obj": b"f /1\n",
        "f2.off": b"#OFF\n",
        "f3.off": b"OFF BINARY\n" + struct.pack("<iii", 3, 2**31 - 1, 0) + struct.pack("<9f", *range(9))
                  + b"\0" * 20,
        "f4.ply": b"ply\nformat ascii 1.0\nelement vertex 999999999999999999\nend_header\n",
        "f10.off": b"STOFF 0 00\n",
        "pairs.csv": b"1,2\n3,4\n",
        "inf.csv": b"inf\n",
        "labels.ljson": b'{"landmarks": {"points": [[0, 0, 0]]}, "labels": 5}',
        "digits.pts": b"version: 1\nn_points: " + b"9" * 5000 + b"\n{\n}\n",
        "empty.npz": b"",
        "random.npz": b"\x01" + bytes(range(256)) * 4,
    }
    ops = {".obj": ("import_face", "filepath"), ".off": ("import_face", "filepath"),
           ".ply": ("import_face", "filepath"), ".npz": ("add_expression_control", "filepath")}
    cases = []
    for name, data in files.items():
        (folder / name).write_bytes(data)
        cases.append((*ops.get(os.path.splitext(name)[1], ("register_scan", "landmarks_path")),
                      str(folder / name)))
    huge = folder / "terabytes.npz"  # an npy header claiming (10^12, 3) doubles
    with zipfile.ZipFile(huge, "w") as z:
        z.writestr("direction.npy", npy_header((10**12, 3)) + b"\0" * 64)
    cases.append(("add_expression_control", "filepath", str(huge)))
    return cases


def child_command(script):
    binary = bpy.app.binary_path
    if binary and "blender" in os.path.basename(binary).lower():
        return [binary, "-b", "--factory-startup", "--python-exit-code", "1", "--python", script]
    return [sys.executable, script]  # Blender as a Python module


def test_reproducers_do_not_kill_blender(ft, addon_name, tmp_path):
    cases = hostile_files(tmp_path)
    script = tmp_path / "child.py"
    script.write_text(f"ROOT = {ROOT!r}\nADDON = {addon_name!r}\nCASES = {cases!r}\n" + CHILD)
    run = subprocess.run(child_command(str(script)), capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    line = [x for x in run.stdout.splitlines() if x.startswith("OUTCOME ")]
    assert line, run.stdout[-3000:] + run.stderr[-3000:]
    outcome = json.loads(line[-1][len("OUTCOME "):])
    assert sorted(outcome) == sorted(os.path.basename(p) for *_, p in cases)
    for name, result in outcome.items():
        assert result["error"] and name in result["error"], (name, result)
        assert result["unchanged"], name
