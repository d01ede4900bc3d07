"""Binding a user's head of another topology to the ICT template, and controls through it.

1. Bind a 50,000-vertex head (the ICT face area with another identity, re-tessellated by the
   scan simulator, posed, in mm: SIMULATED) including the registration: ``bind_head``.
   Peer: nearest-vertex copying, the same registration then scipy's ``cKDTree`` over the fitted
   template and one query per vertex (the binding step alone is compared too).
2. Add 60 controls (6 expressions + 3 transitions of a tensor model, and the 51 ARKit shapes) to
   the bound 50,000-vertex head in Blender: read the binding, carry every displacement through
   it, write keys, properties, drivers and the record. Peer for the carrying step: numpy's gather
   of the nearest vertex's displacement.

Runs in Blender as a module (python3 bench/bench_binding.py) or in a Blender binary
(blender -b --python bench/bench_binding.py).
"""
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "addon"))
sys.path.insert(0, os.path.join(ROOT, "lab"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from common import ict_folder, median_time  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from facetensor.blender import binding as blender_binding  # noqa: E402
from facetensor.blender import controls as blender_controls  # noqa: E402
from facetensor.blender.objects import mesh_to_object  # noqa: E402
from facetensor.data.ict import load_ict  # noqa: E402
from facetensor.model.tensor import fit_tensor  # noqa: E402
from facetensor.registration import ict_template, register_scan  # noqa: E402
from facetensor.synthesise import binding as hb  # noqa: E402
from facetensor_lab.head_binding import simulated_head  # noqa: E402

BLENDSHAPES = {"anger": ["browDown_L", "browDown_R"], "disgust": ["noseSneer_L", "noseSneer_R"],
               "fear": ["eyeWide_L", "eyeWide_R"], "happiness": ["mouthSmile_L", "mouthSmile_R"],
               "sadness": ["mouthFrown_L", "mouthFrown_R"], "surprise": ["jawOpen", "browInnerUp_L"]}

model = load_ict(ict_folder())
template = ict_template(model)
blender_binding.templates.put("face", template)
mesh, scan, _ = simulated_head(model, template, target_vertices=50000, seed=1)
print(f"head: {mesh.n_vertices} vertices (SIMULATED re-tessellation, mm)")

# 1. binding, registration included
ours = median_time(lambda: hb.bind_head(mesh, template), repeat=3)
head = hb.bind_head(mesh, template)
reg_seconds = head.report["registration"]["seconds_total"]


def nearest_vertex_peer():
    reg = register_scan(mesh, template)
    cKDTree(reg.vertices).query(mesh.vertices)


peer = median_time(nearest_vertex_peer, repeat=3)
labels = hb.template_regions(template.mesh.vertices, template.triangles(), template.landmarks["ibug68"])
f = float(head.report["registration"]["units"]["cm_per_unit"])
step = median_time(lambda: hb.bind_to_fitted(mesh.vertices, mesh.triangles(), head.fitted, template.triangles(),
                                             labels, f), repeat=5)
step_peer = median_time(lambda: cKDTree(head.fitted).query(mesh.vertices), repeat=5)
print(f"bind a {mesh.n_vertices}-vertex head incl. registration: {ours:.2f} s (target < 3 s: "
      f"{'met' if ours < 3 else 'NOT met'}; registration {reg_seconds:.2f} s); nearest-vertex peer "
      f"(same registration + cKDTree) {peer:.2f} s; ratio {peer / ours:.2f}x", flush=True)
print(f"  the binding step alone: {step * 1e3:.0f} ms (seams, normals, falloff); cKDTree build + query "
      f"{step_peer * 1e3:.0f} ms; ratio {step_peer / step:.2f}x", flush=True)

# 2. 60 controls on the bound head in Blender
base = template.mesh.vertices
rng = np.random.default_rng(20)
names = model.expression_names
faces, subjects, expressions, levels = [], [], [], []
for s in range(4):
    identity = 0.05 * rng.normal(size=base.shape)
    faces.append(base + identity)
    subjects.append(f"S{s}"), expressions.append("neutral"), levels.append(0)
    for e, shapes in BLENDSHAPES.items():
        offset = sum(model.expression_delta(b)[: len(base)] for b in shapes)
        faces.append(base + identity + (1 + 0.1 * rng.normal()) * offset + 0.005 * rng.normal(size=base.shape))
        subjects.append(f"S{s}"), expressions.append(e), levels.append(1)
tensor = fit_tensor(np.array(faces, np.float32), subjects, expressions, levels, neutral="neutral",
                    source="bench faces")

bpy.ops.wm.read_homefile(use_empty=True)
obj = mesh_to_object(mesh, "head", scale=0.001)
start = time.perf_counter()
blender_binding.bind_object(obj)
print(f"bind_object (Blender, attributes + record included): {time.perf_counter() - start:.2f} s", flush=True)


def add_60():
    a = blender_controls.add_tensor_controls(obj, tensor, transitions="anger:fear, fear:surprise, "
                                                                       "happiness:sadness", replace=True)
    b = blender_controls.add_arkit_controls(obj, model, replace=True)
    assert len(a) + len(b) == 60, (len(a), len(b))


times = []
for _ in range(5):
    start = time.perf_counter()
    add_60()
    times.append(time.perf_counter() - start)
first = times[0]
again = float(np.median(times[1:]))
D = np.stack([model.expression_delta(n)[: template.n_vertices] for n in names[:60] if True][:57]).astype(np.float32)
b = blender_binding.read_binding(obj)
carry = median_time(lambda: b.transfer(D), repeat=5)
nearest = cKDTree(head.fitted).query(mesh.vertices)[1]
carry_peer = median_time(lambda: D[:, nearest] @ b.to_mesh.T, repeat=5)
print(f"add 60 controls (6 expressions + 3 transitions + 51 ARKit) to the bound {mesh.n_vertices}-vertex head: "
      f"first {first * 1e3:.0f} ms, again in place {again * 1e3:.0f} ms (target < 1 s: "
      f"{'met' if max(first, again) < 1 else 'NOT met'})", flush=True)
print(f"  carrying {len(D)} displacements through the binding: {carry * 1e3:.0f} ms; numpy nearest-vertex "
      f"gather {carry_peer * 1e3:.0f} ms; ratio {carry_peer / carry:.2f}x", flush=True)
