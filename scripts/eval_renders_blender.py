"""The Blender half of `make eval` (run by scripts/eval.py):

    blender -b --factory-startup --python scripts/eval_renders_blender.py -- \
        --faces out/eval/render/faces.npz --template out/eval/render/template.obj --out out/eval

Installs the built add-on, imports the template head (the ICT topology with its
UVs) with the add-on's importer, and for each strip in ``faces.npz`` sets the
head's vertices to each face in turn, renders it (Cycles, CPU, no denoising)
and stitches the tiles into ``<out>/<strip>.png`` (rows x columns as the strip's
grid says). faces.npz (loaded without pickle): ``names``, and per name
``<name>__faces`` (k, n, 3) float32 in centimetres, ``<name>__grid`` (rows, cols),
``<name>__labels`` (k,) for the log. The scene's look is scripts/blender_studio.py's, as in the demo.
"""
import argparse
import os
import sys
import time

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from blender_addon_install import install_built  # noqa: E402
from blender_studio import dress, frame, render_tile, save_grid  # noqa: E402

DISTANCE = 0.55   # metres from the face area's centre: forehead to chin fill the frame


def say(text):
    print(f"eval_renders: {text}", flush=True)


def parse():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="eval_renders_blender.py")
    ap.add_argument("--faces", required=True, help=".npz of the strips' vertex arrays")
    ap.add_argument("--template", required=True, help="OBJ with the faces' topology and UVs")
    ap.add_argument("--out", required=True)
    ap.add_argument("--samples", type=int, default=24)
    ap.add_argument("--size", type=int, default=360, help="height of one tile in pixels")
    return ap.parse_args(argv)


def load_strips(path):
    with np.load(path, allow_pickle=False) as z:
        names = [str(n) for n in z["names"]]
        strips = {}
        for n in names:
            faces = np.asarray(z[f"{n}__faces"], np.float32)
            rows, cols = (int(x) for x in z[f"{n}__grid"])
            labels = [str(s) for s in z[f"{n}__labels"]]
            if faces.ndim != 3 or faces.shape[0] != rows * cols or len(labels) != rows * cols:
                raise SystemExit(f"{path}: strip {n} has {faces.shape[0]} faces for a {rows} x {cols} grid")
            strips[n] = (faces, rows, cols, labels)
    return strips


def build_scene(template, args):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    result = bpy.ops.facetensor.import_face(filepath=template, scale=0.01)  # centimetres -> metres
    if result != {"FINISHED"}:
        raise SystemExit(f"importing {template} failed: {result}")
    head = bpy.context.active_object
    head.name = "Face"
    cam = dress(scene, head, args.samples, args.size)
    return scene, head, cam


def set_vertices(head, v):
    head.data.vertices.foreach_set("co", np.ascontiguousarray(v, np.float32).ravel())
    head.data.update()


def render_strip(scene, head, cam, name, faces, rows, cols, labels, args):
    if faces.shape[1] != len(head.data.vertices):
        raise SystemExit(f"strip {name}: {faces.shape[1]} vertices, the template has {len(head.data.vertices)}")
    frame(cam, head, faces.mean(0), DISTANCE)  # one camera for the whole strip, on the mean face
    tiles_dir = os.path.join(args.out, "render", "tiles")
    os.makedirs(tiles_dir, exist_ok=True)
    tiles = []
    for i, (v, label) in enumerate(zip(faces, labels, strict=True)):
        set_vertices(head, v)
        start = time.perf_counter()
        tiles.append(render_tile(scene, os.path.join(tiles_dir, f"{name}_{i:02d}.png")))
        say(f"{name} {i + 1}/{len(labels)} ({label}) in {time.perf_counter() - start:.1f} s")
    save_grid(tiles, rows, cols, os.path.join(args.out, f"{name}.png"))
    say(f"wrote {os.path.join(args.out, name + '.png')}: {rows} x {cols} tiles")


def main():
    args = parse()
    args.out = os.path.abspath(args.out)
    install_built()
    strips = load_strips(args.faces)
    scene, head, cam = build_scene(args.template, args)
    for name, (faces, rows, cols, labels) in strips.items():
        render_strip(scene, head, cam, name, faces, rows, cols, labels, args)


main()
