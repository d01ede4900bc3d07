"""Texture and lighting from Cycles renders with known truth (issue 12, `make eval-photo`'s texture half).

ICT's neutral face wears a procedural skin albedo texture (below) and is rendered by Cycles
(CPU, Blender as a module) through a scaled-orthographic camera of known pose, lit by a
uniform ambient world plus one sun (cast shadows on): SH-like lighting whose direction is
known. The render is then baked with that camera and the SH lighting fitted on the skin, as
for a photo. Reported per case, in out/photo/texture_eval.json (and a Markdown table):
- the lighting direction error in degrees (the fit's first-order direction against the sun's);
- the albedo error on the texels the photo shows (skin, own view weight >= 0.5): mean absolute
  difference in 8-bit sRGB levels between the recovered albedo and the true texture, after one
  gain per channel (the albedo/light scale cannot be told apart from one photo), and, for
  comparison, the same for the baked colours with the shading left in;
- the lighting fit's R^2.

    PYTHONPATH=addon python3 scripts/eval_photo_texture.py --out out/photo [--samples 16]
"""
import argparse
import json
import math
import os
import sys
import time

import bpy
import numpy as np
from mathutils import Matrix

from facetensor import _native
from facetensor.blender import photo as blender_photo
from facetensor.blender.objects import mesh_to_object
from facetensor.data.ict import load_ict
from facetensor.reconstruct import lighting, texture

W = H = 512
SCALE = 0.01  # cm -> m
TRUE_SIZE = 1024

# (yaw degrees, sun direction towards the light in model axes: x the face's left, y up, z out)
CASES = [
    (0, (0.5, 0.4, 0.77)),
    (20, (-0.6, 0.3, 0.74)),
    (-30, (0.2, 0.7, 0.68)),
    (45, (-0.3, -0.2, 0.93)),
]


def skin_albedo(size: int) -> np.ndarray:
    """A procedural skin albedo in sRGB (size x size x 3, row 0 at v = 1): a warm base with
    smooth blotches, a redder band low on the tile, and a fine mottle."""
    v, u = np.mgrid[0:size, 0:size] + 0.5
    u, v = u / size, 1 - v / size
    base = np.array([0.80, 0.60, 0.50])
    blotch = 0.05 * np.sin(2 * math.pi * 3 * u) * np.cos(2 * math.pi * 2 * v) + 0.03 * np.sin(2 * math.pi * 7 * (u + v))
    rng = np.random.default_rng(12)
    mottle = rng.normal(0, 0.01, (size // 8, size // 8)).repeat(8, 0).repeat(8, 1)
    rgb = base + (blotch + mottle)[..., None] * np.array([1.0, 0.8, 0.7])
    rgb[..., 0] += 0.06 * np.exp(-((v - 0.3) / 0.08) ** 2)
    return np.clip(rgb, 0, 1).astype(np.float32)


def camera_for(yaw: float):
    a = math.radians(yaw)
    Ry = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    return _native.reconstruct.Camera(np.diag([1.0, -1.0, -1.0]) @ Ry, 13.0, [W / 2, H / 2 - 25])


def render_case(mesh, albedo_png, yaw, sun_direction, samples, path):
    bpy.ops.wm.read_homefile(use_empty=True)
    albedo_image = bpy.data.images.load(albedo_png)
    scene = bpy.context.scene
    face = mesh_to_object(mesh, "face", scene.collection, SCALE)
    mat = bpy.data.materials.new("skin")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    nodes = mat.node_tree.nodes
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = albedo_image
    mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 1.0
    for name in ("Specular IOR Level", "Specular"):
        if name in bsdf.inputs:
            bsdf.inputs[name].default_value = 0.0
    face.data.materials.append(mat)
    world = bpy.data.worlds.new("ambient")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.35
    scene.world = world
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 2.2
    sun.data.angle = math.radians(2)
    d = np.asarray(sun_direction, float) / np.linalg.norm(sun_direction)
    x = np.cross([0, 1, 0], d)
    x /= np.linalg.norm(x)
    m = np.eye(4)
    m[:3, :3] = np.column_stack([x, np.cross(d, x), d])  # the sun shines along its local -Z
    sun.matrix_world = Matrix(m.tolist())
    scene.collection.objects.link(sun)
    cam = blender_photo._camera_object("camera", camera_for(yaw), mesh.vertices, W, H, SCALE)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = W, H, 100
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)


def gain_aligned_error(got, want):
    """Mean |got * g - want| in 8-bit sRGB levels, g one least-squares gain per channel in linear light."""
    gl, wl = lighting.srgb_to_linear(got), lighting.srgb_to_linear(want)
    g = (gl * wl).sum(0) / np.maximum((gl * gl).sum(0), 1e-12)
    return float(np.abs(lighting.linear_to_srgb(gl * g) - want).mean() * 255)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/photo")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--ict", default=None)
    args = ap.parse_args(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else None)
    os.makedirs(args.out, exist_ok=True)
    model = load_ict(args.ict)
    mesh = model.neutral
    layout = texture.ict_layout(mesh, model.landmarks68)
    truth = skin_albedo(TRUE_SIZE)
    truth_png = os.path.join(os.path.abspath(args.out), "true_albedo.png")
    texture.write_png(truth_png, truth)
    rows = []
    for yaw, sun in CASES:
        path = os.path.join(os.path.abspath(args.out), f"render_yaw{yaw:+d}.png")
        start = time.perf_counter()
        bpy.ops.wm.read_homefile(use_empty=True)
        render_case(mesh, truth_png, yaw, sun, args.samples, path)
        render_seconds = time.perf_counter() - start
        photo = _native.reconstruct.read_image(path)[..., :3]
        result = texture.texture_face(mesh.vertices, layout, camera_for(yaw), np.ascontiguousarray(photo))
        baked = result.baked
        skin = baked.texel_values(layout.triangles, layout.skin.astype(np.float32)[:, None]).reshape(-1) > 0.999
        shown = skin & (np.asarray(baked.observed).reshape(-1) >= 0.5)
        want = truth.reshape(-1, 3)[shown]
        fit = result.lighting
        d = np.asarray(sun) / np.linalg.norm(sun)
        row = {
            "yaw_degrees": yaw,
            "sun_direction": np.round(d, 4).tolist(),
            "found_direction": np.round(fit.direction, 4).tolist(),
            "direction_error_degrees": round(lighting.direction_error_degrees(fit.direction, d), 2),
            "r2": round(fit.r2, 4),
            "albedo_error_levels": round(gain_aligned_error(result.albedo.reshape(-1, 3)[shown], want), 2),
            "lit_colour_error_levels": round(gain_aligned_error(result.colour.reshape(-1, 3)[shown], want), 2),
            "texels_compared": int(shown.sum()),
            "render_seconds": round(render_seconds, 1),
            "texture_seconds": {k: round(v, 3) for k, v in result.seconds.items()},
        }
        rows.append(row)
        texture.write_png(os.path.join(args.out, f"albedo_yaw{yaw:+d}.png"), result.albedo)
        print(json.dumps(row), flush=True)
    summary = {
        "what": "Cycles renders of ICT's neutral face with a procedural albedo, ambient + one sun; texture and "
                "SH lighting recovered with the known camera",
        "render": {"size": [W, H], "samples": args.samples, "engine": "Cycles CPU", "view_transform": "Standard"},
        "cases": rows,
        "mean_direction_error_degrees": round(float(np.mean([r["direction_error_degrees"] for r in rows])), 2),
        "mean_albedo_error_levels": round(float(np.mean([r["albedo_error_levels"] for r in rows])), 2),
        "mean_lit_colour_error_levels": round(float(np.mean([r["lit_colour_error_levels"] for r in rows])), 2),
    }
    with open(os.path.join(args.out, "texture_eval.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    lines = ["| yaw | sun direction | direction error (deg) | R^2 | albedo error (levels) | shading left in (levels) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['yaw_degrees']} | {r['sun_direction']} | {r['direction_error_degrees']} | {r['r2']} | "
                     f"{r['albedo_error_levels']} | {r['lit_colour_error_levels']} |")
    with open(os.path.join(args.out, "texture_eval.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
