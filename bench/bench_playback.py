"""Playback: frames per second of ``scene.frame_set`` on a 50,150-vertex head with 60
animated facetensor controls (shape keys driven by Python-free AVERAGE drivers), against
the same keys driven by Python scripted drivers (``float(x)``, which Blender's simple-
expression evaluator does not take, so Python runs every frame). The issue's target is
60 fps or more for ours. The mesh is generated (a UV sphere the size of a head, in cm), the
displacements smooth random fields; what is measured is Blender's evaluation of the keys.

Then a breakdown of where a frame goes, each line the milliseconds of one ``frame_set`` (wall
clock, and the process's CPU time, which a busy machine inflates less): with 60, 30, 10, 1 and
0 of the 60 keys non-zero (the others' properties held at 0); with the evaluated normals read
each frame (what drawing adds); with a bound head's 7 point attributes and 3 landmark vertex
groups added; with the keys keyed on the Key instead of driven; with no shape keys at all (the
object still animated); and with no shape keys but the mesh re-evaluated each frame (Blender's
own mesh evaluation). From these: the cost of one non-zero key a frame and per vertex, and
how many keys may be non-zero at once for 60 fps.

Runs in a Blender binary (blender -b --factory-startup --python bench/bench_playback.py)
or in Blender as a module (python3 bench/bench_playback.py).
"""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "addon"))

import bpy  # noqa: E402, I001  (first: Blender as a module provides bmesh only once bpy is imported)
import bmesh  # noqa: E402
import numpy as np  # noqa: E402

from facetensor.blender.controls import add_controls  # noqa: E402
from facetensor.blender.objects import base_coordinates, evaluated_coordinates, fcurves_of  # noqa: E402
from facetensor.controls import control_from_displacement  # noqa: E402
from facetensor.controls.records import ModelSource  # noqa: E402

N_CONTROLS, FRAMES, REPEAT = 60, 100, 5
BREAKDOWN_FRAMES = range(10, 60)


def head(u=252, v=200):
    me = bpy.data.meshes.new("head")
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=u, v_segments=v, radius=10.0)  # cm, a head's size
    bm.to_mesh(me)
    bm.free()
    obj = bpy.data.objects.new("head", me)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def keyframes(i):
    """Control i: 0 -> 1 -> 0 over the range, out of phase with the others."""
    return ((1, 0.0), (1 + (i % 50) + 10, 1.0), (FRAMES, 0.0))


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
        for frame, value in keyframes(i):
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


def frame_ms(each=None):
    """(wall, CPU) milliseconds of one frame_set, the better of two passes over BREAKDOWN_FRAMES;
    ``each`` is called after every frame."""
    scene = bpy.context.scene
    for f in range(1, 4):  # warm-up
        scene.frame_set(f)
    best = (float("inf"), float("inf"))
    for _ in range(2):
        wall, cpu = time.perf_counter(), time.process_time()
        for f in BREAKDOWN_FRAMES:
            scene.frame_set(f)
            if each:
                each()
        best = min(best, (time.perf_counter() - wall, time.process_time() - cpu))
    return tuple(1e3 * t / len(BREAKDOWN_FRAMES) for t in best)


def non_zero(obj, k):
    """Only the first k controls animated; the others' properties held at 0 (their keys at 0,
    which Blender skips)."""
    curves = {fc.data_path: fc for fc in fcurves_of(obj.animation_data.action)}
    for i in range(N_CONTROLS):
        prop = f"facetensor_c{i:02d}"
        curves[f'["{prop}"]'].mute = i >= k
        if i >= k:
            obj[prop] = 0.0
    obj.update_tag()


def breakdown(obj, n):
    """[(label, (wall ms, CPU ms))] of one frame in each case, and the non-zero key count of each
    of the first rows."""
    rows, counts = [], (60, 30, 10, 1, 0)
    for k in counts:
        non_zero(obj, k)
        rows.append((f"{k:2d} of {N_CONTROLS} keys non-zero (drivers)", frame_ms()))
    non_zero(obj, N_CONTROLS)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    normals = np.empty(len(obj.data.vertices) * 3, np.float32)

    def read_normals():
        obj.evaluated_get(depsgraph).data.vertices.foreach_get("normal", normals)
    rows.append((f"{N_CONTROLS} non-zero, evaluated normals read each frame", frame_ms(read_normals)))
    me = obj.data  # what a bound head also carries: the binding's 7 point attributes, landmark groups
    for name, kind, width in (("ft_bind_corner_0", "INT", 1), ("ft_bind_corner_1", "INT", 1),
                              ("ft_bind_corner_2", "INT", 1), ("ft_bind_barycentric", "FLOAT_VECTOR", 3),
                              ("ft_bind_weight", "FLOAT", 1), ("ft_bind_offset", "FLOAT", 1),
                              ("ft_bind_region", "INT", 1)):
        values = np.ones(n * width, np.int32 if kind == "INT" else np.float32)
        me.attributes.new(name, kind, "POINT").data.foreach_set("vector" if width == 3 else "value", values)
    for name in ("ft_landmarks_33", "ft_landmarks_43", "ft_landmarks_68"):
        obj.vertex_groups.new(name=name).add(list(range(0, n, 1000)), 1.0, "REPLACE")
    me.update()
    rows.append((f"{N_CONTROLS} non-zero, with the binding's attributes and 3 landmark vertex groups", frame_ms()))
    key = obj.data.shape_keys
    for fc in list(key.animation_data.drivers):  # the same values keyed on the Key itself
        key.driver_remove(fc.data_path)
    for i, block in enumerate(key.key_blocks[1:]):
        for frame, value in keyframes(i):
            block.value = value
            block.keyframe_insert("value", frame=frame)
    rows.append((f"{N_CONTROLS} non-zero, keyed on the Key, no drivers", frame_ms()))
    obj.shape_key_clear()
    rows.append(("no shape keys (the object still animated)", frame_ms()))

    def retag():
        obj.data.update_tag()
        bpy.context.view_layer.update()
    rows.append(("no shape keys, the mesh re-evaluated each frame", frame_ms(retag)))
    return rows, counts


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

set_drivers(obj, python=False)
rows, counts = breakdown(obj, n)  # changes the object: last
for label, (wall, cpu) in rows:
    print(f"breakdown: {label}: {wall:.2f} ms a frame ({cpu:.2f} ms CPU)")
by_count = {k: r[1] for k, r in zip(counts, rows[:len(counts)], strict=True)}
for i, unit in ((0, "ms"), (1, "ms CPU")):
    per_key = (by_count[N_CONTROLS][i] - by_count[1][i]) / (N_CONTROLS - 1)
    base = by_count[0][i]
    room = int((1e3 / 60 - base) / per_key) if per_key > 0 else N_CONTROLS
    print(f"breakdown ({unit}): each non-zero key {per_key:.3f} {unit} a frame ({1e6 * per_key / n:.2f} ns per "
          f"vertex), the frame without any {base:.2f} {unit}; 60 fps leaves room for {room} keys non-zero at once "
          f"on {n:,} vertices")
