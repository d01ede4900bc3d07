"""The demo's Blender half (run by `make demo`):

    blender -b --factory-startup --python scripts/demo_blender.py -- \
        --model out/happiness.npz --face out/simulated/S0050_NE00.ply --out out

Installs the built add-on, imports an unseen subject's neutral full head (UVs
from the ICT template), adds the happiness control, keyframes it 0 -> 1 -> 0,
saves out/demo.blend and renders out/demo.png, a strip at several intensities
(Cycles on the CPU).
"""
import argparse
import importlib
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

STRIP_INTENSITIES = (0.0, 0.25, 0.5, 0.75, 1.0)
RAMP = 24  # frames from 0 to 1


def parse():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="demo_blender.py")
    ap.add_argument("--model", required=True)
    ap.add_argument("--face", required=True, help="the unseen subject's neutral mesh")
    ap.add_argument("--uv-template", default=None,
                    help="OBJ with the same topology and UVs (default: the ICT neutral under $FACETENSOR_ICT)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out"))
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--size", type=int, default=480, help="height of one frame in pixels")
    return ap.parse_args(argv)


def fcurves(action):
    """An action's F-curves: flat before Blender 4.4, in layers/strips/channel bags after."""
    if hasattr(action, "layers") and action.layers:
        return [fc for layer in action.layers for strip in layer.strips
                for bag in strip.channelbags for fc in bag.fcurves]
    return list(action.fcurves)


def build_scene(ft, args):
    mesh_io = importlib.import_module(ft + ".io.mesh")
    face = mesh_io.read_mesh(args.face)
    template_path = args.uv_template or os.path.join(os.environ.get("FACETENSOR_ICT", ""), "FaceXModel",
                                                     "generic_neutral_mesh.obj")
    template = mesh_io.read_mesh(template_path)
    if face.n_vertices != template.n_vertices or not np.array_equal(face.face_indices, template.face_indices):
        raise SystemExit(f"{args.face} does not have the topology of {template_path}")
    textured = os.path.join(args.out, "unseen_neutral.obj")
    mesh_io.write_mesh(textured, template.with_vertices(face.vertices))

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.facetensor.import_face(filepath=textured, scale=0.01)  # centimetres -> metres
    head = bpy.context.active_object
    head.name = "UnseenSubject"
    bpy.ops.facetensor.add_expression_control(filepath=args.model)
    prop = "facetensor_happiness"

    # 0 -> 1 -> 0, linear so each frame's intensity is exact
    for key_frame, value in [(1, 0.0), (1 + RAMP, 1.0), (1 + 2 * RAMP, 0.0)]:
        head[prop] = value
        head.keyframe_insert(f'["{prop}"]', frame=key_frame)
    for fc in fcurves(head.animation_data.action):
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
    scene.frame_start, scene.frame_end = 1, 1 + 2 * RAMP

    cam = dress(scene, head, args.samples, args.size)
    co = np.empty(len(head.data.vertices) * 3, np.float32)
    head.data.vertices.foreach_get("co", co)
    frame(cam, head, co.reshape(-1, 3), distance=0.75)
    path = os.path.join(args.out, "demo.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    print(f"saved {path}")
    return scene, head, prop


def render_strip(scene, head, prop, args):
    frames_dir = os.path.join(args.out, "frames")
    os.makedirs(frames_dir, exist_ok=True)
    tiles = []
    for t in STRIP_INTENSITIES:
        frame_number = 1 + round(t * RAMP)
        scene.frame_set(frame_number)
        assert abs(head[prop] - t) < 1e-6, (head[prop], t)
        start = time.perf_counter()
        tiles.append(render_tile(scene, os.path.join(frames_dir, f"happiness_{t:.2f}.png")))
        print(f"rendered frame {frame_number} ({prop} = {t:.2f}) in {time.perf_counter() - start:.1f} s")
    path = os.path.join(args.out, "demo.png")
    save_grid(tiles, 1, len(tiles), path)
    print(f"wrote {path}: {len(tiles)} frames, {prop} = {', '.join(f'{t:g}' for t in STRIP_INTENSITIES)}")


def main():
    args = parse()
    args.out = os.path.abspath(args.out)
    os.makedirs(args.out, exist_ok=True)
    ft = install_built()
    scene, head, prop = build_scene(ft, args)
    render_strip(scene, head, prop, args)


main()
