"""21 facetensor controls (6 expressions + 15 transitions of a 7-class tensor model) on the
26,719-vertex ICT head, through the add-on's own path (specs, shape keys, properties,
drivers, record), new and again in place. docs/blender-controls.md quotes the figure;
the tests check the result, this measures the time (it was a test's wall-clock assert).

Runs in Blender as a module (python3 bench/bench_tensor_controls.py) or in a Blender
binary (blender -b --python bench/bench_tensor_controls.py).
"""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "addon"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from common import ict_folder, report  # noqa: E402

from facetensor.blender.controls import add_tensor_controls  # noqa: E402
from facetensor.blender.objects import mesh_to_object  # noqa: E402
from facetensor.io.mesh import read_mesh  # noqa: E402
from facetensor.model.tensor import fit_tensor  # noqa: E402

BLENDSHAPES = {"anger": ["browDown_L", "browDown_R"], "disgust": ["noseSneer_L", "noseSneer_R"],
               "fear": ["eyeWide_L", "eyeWide_R"], "happiness": ["mouthSmile_L", "mouthSmile_R"],
               "sadness": ["mouthFrown_L", "mouthFrown_R"], "surprise": ["jawOpen", "browInnerUp_L"]}

ict = ict_folder()
mesh = read_mesh(os.path.join(ict, "FaceXModel", "generic_neutral_mesh.obj"))
shapes = np.load(os.path.join(ict, "shapes.npz"), allow_pickle=False)
names = list(shapes["expression_names"])
base = mesh.vertices.astype(np.float64)
rng = np.random.default_rng(20)
faces, subjects, expressions, levels = [], [], [], []
for s in range(4):  # four subjects, the neutral and each expression at one level
    identity = 0.05 * rng.normal(size=base.shape)
    faces.append(base + identity)
    subjects.append(f"S{s}"), expressions.append("neutral"), levels.append(0)
    for e, blendshapes in BLENDSHAPES.items():
        offset = sum(shapes["expression"][names.index(b)] - base for b in blendshapes)
        faces.append(base + identity + (1 + 0.1 * rng.normal()) * offset + 0.005 * rng.normal(size=base.shape))
        subjects.append(f"S{s}"), expressions.append(e), levels.append(1)
model = fit_tensor(np.array(faces, np.float32), subjects, expressions, levels, neutral="neutral",
                   source="bench faces")


def timed(repeat=5):
    new, again = [], []
    for _ in range(repeat):
        bpy.ops.wm.read_homefile(use_empty=True)
        obj = mesh_to_object(mesh, "head")
        start = time.perf_counter()
        assert len(add_tensor_controls(obj, model, transitions="all")) == 21
        new.append(time.perf_counter() - start)
        start = time.perf_counter()
        add_tensor_controls(obj, model, transitions="all")
        again.append(time.perf_counter() - start)
    return float(np.median(new)), float(np.median(again))


new, again = timed()
print(f"Blender version: {bpy.app.version_string}")
report("21 tensor controls on the 26,719-vertex ICT head, new", new, target=1.0)
report("21 tensor controls on the 26,719-vertex ICT head, again in place", again, target=1.0)
