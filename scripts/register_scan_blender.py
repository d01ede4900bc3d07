"""Register the face template to a scan in headless Blender:

    blender -b --factory-startup --python scripts/register_scan_blender.py -- \
        --scan scan.obj [--landmarks scan.ljson] [--units mm] --out out/scan.blend [--png out/scan.png]

Installs the built add-on (dist/facetensor-*.zip) as scripts/demo_blender.py
does, imports the scan with the add-on's importer (vertex order kept; UVs, and
the texture beside the file if the OBJ's .mtl names one), runs the
*Register Template to Scan* operator (facetensor.register_scan), puts both
objects in metres (the scan's units, given or detected, set the scale) with the
face looking down -y, and saves the .blend: the registered object sits on
the scan, carrying the ``ft_residual_mm`` / ``ft_residual`` attributes and the
``facetensor_registration`` report. ``--png`` also renders the scan (left), the template
before the non-rigid fit (middle)
and the registered template coloured by its residual, blue 0 mm to red 2 mm
(right), side by side (Cycles on the CPU, no denoising); the shift is for the
picture only, the saved file keeps them aligned.
Prints the registration report (JSON) on a line starting with ``report:``.
"""
import argparse
import importlib
import json
import math
import os
import re
import sys
import time

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from blender_addon_install import install_built  # noqa: E402
from blender_studio import dress  # noqa: E402


def say(text):
    print(f"register_scan: {text}", flush=True)


def parse():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="register_scan_blender.py")
    ap.add_argument("--scan", required=True, help="the scan mesh (.obj, .ply, .off, .stl, .wrl)")
    ap.add_argument("--landmarks", default="", help="the 68 iBUG points on the scan (.ljson, CSV, ...)")
    ap.add_argument("--units", choices=("mm", "cm", "m"), default=None,
                    help="the scan's length unit (default: detected)")
    ap.add_argument("--out", required=True, help="the .blend to write")
    ap.add_argument("--png", default=None, help="also render the scan and the result side by side")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--size", type=int, default=360, help="height of the picture in pixels")
    return ap.parse_args(argv)


def world_vertices(obj):
    co = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", co)
    M = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]


def texture_of(scan_path):
    """The image an OBJ's .mtl names as map_Kd, if it exists."""
    if not scan_path.lower().endswith(".obj"):
        return None
    folder = os.path.dirname(os.path.abspath(scan_path))
    with open(scan_path, encoding="utf-8", errors="replace") as fh:
        libs = [line.split(None, 1)[1].strip() for line in fh if line.startswith("mtllib ")]
    for lib in libs:
        path = os.path.join(folder, lib)
        if os.path.isfile(path):
            with open(path, encoding="utf-8", errors="replace") as fh:
                for line in fh:
                    m = re.match(r"\s*map_Kd\s+(.+)", line)
                    if m and os.path.isfile(os.path.join(folder, m.group(1).strip())):
                        return os.path.join(folder, m.group(1).strip())
    return None


def residual_material():
    mat = bpy.data.materials.new("Residual")
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    bsdf = nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value = 0.6
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_name = "ft_residual"
    mat.node_tree.links.new(attr.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def textured(obj, image_path):
    mat = obj.data.materials[0]
    nodes = mat.node_tree.nodes
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = bpy.data.images.load(image_path)
    mat.node_tree.links.new(tex.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])


def render(scene, scan, before, result, args):
    """Left to right: the scan, the template before the non-rigid fit (its rigid pose), the result."""
    dress(scene, scan, args.samples, args.size)  # skin, world, lights, 85 mm camera, Cycles CPU
    if args.texture:
        textured(scan, args.texture)
    result.data.materials.append(residual_material())
    bpy.context.view_layer.update()
    S = world_vertices(scan)
    width = float(np.ptp(S[:, 0]))
    before.location.x += 1.1 * width  # side by side, for the picture only
    result.location.x += 2.2 * width
    bpy.context.view_layer.update()
    both = np.concatenate([S, world_vertices(before), world_vertices(result)])
    lo, hi = both.min(0), both.max(0)
    centre = (lo + hi) / 2
    cam = scene.camera
    scene.render.resolution_x = int(args.size * 2.2)
    scene.render.resolution_y = args.size
    half_fov = math.atan(cam.data.sensor_width / 2 / cam.data.lens)  # the horizontal one (wider image)
    half_w = max((hi[0] - lo[0]) / 2, (hi[2] - lo[2]) / 2 * 2.2) * 1.1
    cam.location = (centre[0], lo[1] - half_w / math.tan(half_fov), centre[2])
    for light in (o for o in scene.objects if o.type == "LIGHT"):
        light.location.x += centre[0]
    scene.render.filepath = os.path.abspath(args.png)
    start = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    say(f"rendered {args.png} in {time.perf_counter() - start:.1f} s")
    before.location.x -= 1.1 * width  # aligned again for the saved file
    result.location.x -= 2.2 * width


def main():
    args = parse()
    ft = install_built()
    registration = importlib.import_module(ft + ".blender.registration")

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.facetensor.import_face(filepath=os.path.abspath(args.scan), scale=1.0)
    scan = bpy.context.active_object
    say(f"imported {args.scan}: {len(scan.data.vertices)} vertices, {len(scan.data.polygons)} faces")
    start = time.perf_counter()
    bpy.ops.facetensor.register_scan(landmarks_path=os.path.abspath(args.landmarks) if args.landmarks else "",
                                     units=args.units or "AUTO")
    result = bpy.context.active_object
    say(f"registered in {time.perf_counter() - start:.1f} s: {result.name}")
    report = registration.short_report_of(result)
    print("report: " + json.dumps(report), flush=True)

    # The template before the non-rigid fit: its mean shape in the final rigid pose (scan units).
    objects = importlib.import_module(ft + ".blender.objects")
    template = registration.default_template()
    pose = report["pose"]
    similarity = importlib.import_module(ft + "._native").core.Similarity(
        np.array(pose["rotation"]), np.array(pose["translation_cm"]), pose["scale"])
    posed = similarity.apply(template.mesh.vertices) / report["units"]["cm_per_unit"]
    before = objects.mesh_to_object(template.mesh.with_vertices(posed), "template_before", scene.collection)
    # All in metres, y-up scan data turned z-up, the face looking to -y, centred at the origin.
    s = report["units"]["cm_per_unit"] * 0.01
    for obj in (scan, before, result):
        obj.scale = (s, s, s)
        obj.rotation_euler = (math.radians(90), 0, 0)
    bpy.context.view_layer.update()
    centre = world_vertices(result).mean(0)
    for obj in (scan, before, result):
        obj.location = tuple(-centre)
    bpy.context.view_layer.update()
    assert np.allclose(np.array(scan.matrix_world), np.array(result.matrix_world))

    out = os.path.abspath(args.out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    args.texture = texture_of(args.scan) if scan.data.uv_layers else None
    if args.png:
        os.makedirs(os.path.dirname(os.path.abspath(args.png)), exist_ok=True)
        render(scene, scan, before, result, args)
    bpy.ops.wm.save_as_mainfile(filepath=out)
    say(f"saved {out}")


main()
