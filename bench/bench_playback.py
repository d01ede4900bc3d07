"""Playback: frames per second of ``scene.frame_set`` on a 50,150-vertex head with 60
animated facetensor controls (shape keys driven by Python-free AVERAGE drivers), against
the same keys driven by Python scripted drivers (``float(x)``, which Blender's simple-
expression evaluator does not take, so Python runs every frame). The issue's target is
60 fps or more for ours. The mesh is generated (a UV sphere the size of a head, in cm), the
displacements smooth random fields; what is measured is Blender's evaluation of the keys.

Runs in a Blender binary (blender -b --factory-startup --python bench/bench_playback.py)
or in Blender as a module (python3 bench/bench_playback.py).
"""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "addon"))

import bmesh  # noqa: E402
import bpy  # noqa: E402
import numpy as np  # noqa: E402

from facetensor.blender.controls import add_controls  # noqa: E402
from facetensor.blender.objects import base_coordinates, evaluated_coordinates  # noqa: E402
from facetensor.controls import control_from_displacement  # noqa: E402
from facetensor.controls.records import ModelSource  # noqa: E402

N_CONTROLS, FRAMES, REPEAT = 60, 100, 5


def head(u=252, v=200):
    me = bpy.data.meshes.new("head")
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=u, v_segments=v, radius=10.0)  # cm, a head's size
    bm.to_mesh(me)
    bm.free()
    obj = bpy.data.objects.new("head", me)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def controlled_head():
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = head()
    rest = base_coordinates(obj).astype(np.float64)
    rng = np.random.default_rng(0)
    specs = []
    for i in range(N_CONTROLS):  # smooth fields: a few sines of the position, up to ~1 cm
        k = rng.normal(size=(3, 3)) * 0.3
        delta = np.sin(rest @ k + rng.uniform(0, 6, 3)) * 0.3
        specs.append(control_from_displacement(f"c{i:02d}", delta, (-1.0, 2.0), "expression",
                                               ModelSource("tensor_expression", learnt_from="bench")))
    add_controls(obj, specs)
    for i in range(N_CONTROLS):  # each control 0 -> 1 -> 0 over the range, out of phase
        prop = f"facetensor_c{i:02d}"
        for frame, value in ((1, 0.0), (1 + (i % 50) + 10, 1.0), (FRAMES, 0.0)):
            obj[prop] = value
            obj.keyframe_insert(f'["{prop}"]', frame=frame)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, FRAMES
    return obj


def set_drivers(obj, python: bool):
    """Every control's driver as facetensor makes it (AVERAGE of the property), or as a Python
    scripted driver of the same value."""
    bpy.context.preferences.filepaths.use_scripts_auto_execute = True  # else Python drivers are blocked
    for fc in obj.data.shape_keys.animation_data.drivers:
        d = fc.driver
        if python:
            d.type = "SCRIPTED"
            d.expression = f"float({d.variables[0].name})"
            assert not d.is_simple_expression
        else:
            d.type = "AVERAGE"
    bpy.context.view_layer.update()


def fps():
    scene = bpy.context.scene
    for f in range(1, 11):  # warm-up
        scene.frame_set(f)
    start = time.perf_counter()
    for f in range(1, FRAMES + 1):
        scene.frame_set(f)
    return FRAMES / (time.perf_counter() - start)


obj = controlled_head()
n = len(obj.data.vertices)
at_37 = {}
runs = {False: [], True: []}
for _ in range(REPEAT):  # interleaved, so a busy machine slows both kinds alike
    for python in (False, True):
        set_drivers(obj, python)
        runs[python].append(fps())
        bpy.context.scene.frame_set(37)
        at_37[python] = evaluated_coordinates(obj)
assert np.allclose(at_37[True], at_37[False], atol=1e-5), "the two kinds of driver disagree"
ours, python = float(np.median(runs[False])), float(np.median(runs[True]))
print(f"Blender version: {bpy.app.version_string}; load average {os.getloadavg()[0]:.1f} on "
      f"{os.cpu_count()} cores")
print(f"playback, {n:,} vertices, {N_CONTROLS} driven shape keys: {ours:.1f} fps with facetensor's "
      f"AVERAGE drivers (target >= 60 fps: {'met' if ours >= 60 else 'NOT met'}), "
      f"{python:.1f} fps with Python scripted drivers; ratio {ours / python:.2f}x "
      f"({1e3 / ours:.1f} ms vs {1e3 / python:.1f} ms a frame; medians of {REPEAT} interleaved runs)")
