"""50 shape keys on the 26,719-vertex ICT head, written with foreach_set from float32.

Issue 2's figure: under 0.5 s for 50 keys. Peers in the same Blender: the same
keys set vertex by vertex from Python (timed on 2 keys, scaled to 50), and
foreach_set from a Python list.

Runs in Blender as a module (python3 bench/bench_shape_keys.py) or in a Blender
binary (blender -b --python bench/bench_shape_keys.py).
"""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "addon"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from common import ict_folder, report  # noqa: E402

from facetensor.blender.objects import mesh_to_object  # noqa: E402
from facetensor.io.mesh import read_mesh  # noqa: E402

N_KEYS = 50
mesh = read_mesh(os.path.join(ict_folder(), "FaceXModel", "generic_neutral_mesh.obj"))
rng = np.random.default_rng(0)
deltas = (rng.normal(size=(N_KEYS,) + mesh.vertices.shape) * 0.01).astype(np.float32)


def fresh_object():
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = mesh_to_object(mesh, "head")
    obj.shape_key_add(name="Basis", from_mix=False)
    return obj


def add_keys_foreach_set(obj, n=N_KEYS):
    base = mesh.vertices.astype(np.float32)
    for k in range(n):
        obj.shape_key_add(name=f"k{k}", from_mix=False).data.foreach_set("co", (base + deltas[k]).ravel())


def add_keys_list(obj, n=N_KEYS):
    base = mesh.vertices.astype(np.float32)
    for k in range(n):
        obj.shape_key_add(name=f"k{k}", from_mix=False).data.foreach_set("co", (base + deltas[k]).ravel().tolist())


def add_keys_per_vertex(obj, n):
    base = mesh.vertices.astype(np.float32)
    for k in range(n):
        block = obj.shape_key_add(name=f"k{k}", from_mix=False)
        for point, co in zip(block.data, base + deltas[k], strict=True):
            point.co = co


def timed(add, n=N_KEYS, repeat=5):
    times = []
    for _ in range(repeat):
        obj = fresh_object()
        start = time.perf_counter()
        add(obj, n)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


ours = timed(add_keys_foreach_set)
as_list = timed(add_keys_list, repeat=3)
per_vertex = timed(add_keys_per_vertex, n=2, repeat=3) * N_KEYS / 2
print(f"Blender version: {bpy.app.version_string}")
report(f"{N_KEYS} shape keys x 26,719 vertices, foreach_set float32", ours, as_list, "foreach_set from lists",
       target=0.5)
report(f"{N_KEYS} shape keys x 26,719 vertices, foreach_set float32", ours, per_vertex,
       "per-vertex Python loop (2 keys timed, x25)")
