"""make eval-photo's figures for the real photos (einstein, breakingbad, takeo, lenna), under out/photo/:

- ``<name>_overlay.png``: the photo with its landmarks (green), the fitted landmarks (red) and the
  fitted face area's vertices (blue dots) as the fit's camera projects them;
- ``<name>_views.png``: the reconstructed, textured face rendered from 3 viewpoints (yaw -35, 0, +35);
- ``<name>_strip.png``: the paper's figure 10, the textured face with a two-class frowning <-> smiling
  control (trained here on ICT faces: smile_frown.npz) moved across its range.

All from ``facetensor.reconstruct.reconstruct_photo`` and ``blender.photo.build_face_from_photo``
(the Face from Photo path), rendered with Cycles on the CPU, denoising off, in Blender background:

    blender -b --factory-startup --python scripts/photo_figures.py -- --out out/photo [--strip einstein,...]
"""
import argparse
import math
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [os.path.join(ROOT, "addon"), ROOT]

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from mathutils import Matrix  # noqa: E402

from facetensor import _native  # noqa: E402
from facetensor.blender import photo as blender_photo  # noqa: E402
from facetensor.data.ict import FACE_AREA  # noqa: E402
from facetensor.model.two_class import fit_two_class  # noqa: E402
from facetensor.reconstruct.pipeline import photo_model, reconstruct_photo, texture_layout_of  # noqa: E402
from tests.data_paths import ict_folder, shared_data  # noqa: E402

PHOTOS = (("einstein", "einstein.jpg", "einstein.pts"), ("breakingbad", "breakingbad.jpg", "breakingbad.pts"),
          ("takeo", "takeo.ppm", "takeo.pts"), ("lenna", "lenna.png", "lenna.ljson"))
SCALE = 0.01  # cm -> m, as Face from Photo imports
VIEW_W, VIEW_H = 300, 360
YAWS = (-35, 0, 35)
STRIP_STEPS = 5


def smile_frown_model(model, path):
    """frowning -> smiling on ICT's topology: 12 identities with each expression pair."""
    ict = model.ict
    names = list(ict.expression_names)
    rng = np.random.default_rng(0)
    faces, labels = [], []
    for _ in range(12):
        w = rng.normal(size=ict.identity_deltas.shape[0]) * 0.8
        base = ict.neutral.vertices + np.tensordot(w, ict.identity_deltas, 1)
        for label, keys in (("frowning", ("mouthFrown_L", "mouthFrown_R", "browDown_L", "browDown_R")),
                            ("smiling", ("mouthSmile_L", "mouthSmile_R", "cheekSquint_L", "cheekSquint_R"))):
            faces.append(base + sum(ict.expression_deltas[names.index(k)] for k in keys if k in names))
            labels.append(label)
    m = fit_two_class(np.asarray(faces, np.float32), labels, ("frowning", "smiling"), source="ICT faces")
    m.save(path)
    return path


def overlay(photo, fit, vertices, path):
    img = photo[..., :3].copy() if photo.ndim == 3 else np.repeat(photo[..., None], 3, 2)
    if img.shape[2] == 1:
        img = np.repeat(img, 3, 2)
    h, w = img.shape[:2]
    r = max(1, round(max(w, h) / 300))

    def dots(points, colour, radius):
        for x, y in points[np.isfinite(points).all(1)]:
            x0, y0 = int(round(x)), int(round(y))
            img[max(0, y0 - radius):min(h, y0 + radius + 1), max(0, x0 - radius):min(w, x0 + radius + 1)] = colour

    dots(np.asarray(fit.camera.project(vertices[:FACE_AREA:7])), (60, 110, 255), max(0, r // 2))
    dots(fit.landmarks, (40, 220, 40), r + 1)
    dots(fit.projected, (240, 40, 40), r)
    _native.reconstruct.write_png(path, np.ascontiguousarray(img))


def view_camera(face, yaw):
    """An orthographic camera looking at the face's front (model +z) turned by ``yaw`` degrees."""
    co = np.array([v.co[:] for v in face.data.vertices[:FACE_AREA]]) * SCALE
    centre = (co.min(0) + co.max(0)) / 2
    a = math.radians(yaw)
    forward = np.array([math.sin(a), 0, math.cos(a)])  # from the face towards the camera
    x = np.cross([0, 1, 0], forward)
    m = np.eye(4)
    m[:3, :3] = np.column_stack([x, [0, 1, 0], forward])  # Blender cameras look down local -Z
    m[:3, 3] = centre + 1.0 * forward
    data = bpy.data.cameras.new(f"view{yaw}")
    data.type = "ORTHO"
    data.ortho_scale = float((co.max(0) - co.min(0))[1] * 1.15)
    cam = bpy.data.objects.new(f"view{yaw}", data)
    cam.matrix_world = Matrix(m.tolist())
    bpy.context.scene.collection.objects.link(cam)
    return cam


def render(scene, cam, path, samples):
    scene.camera = cam
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = VIEW_W, VIEW_H, 100
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return _native.reconstruct.read_image(path)[..., :3]


def light_scene(scene):
    world = bpy.data.worlds.new("ambient")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.8
    scene.world = world
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 1.5
    sun.rotation_euler = (math.radians(-20), math.radians(15), 0)  # from the front, a little above
    scene.collection.objects.link(sun)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/photo")
    ap.add_argument("--samples", type=int, default=12)
    ap.add_argument("--strip", default=",".join(p[0] for p in PHOTOS), help="the photos to make strips for")
    args = ap.parse_args(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [])
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    model = photo_model(str(ict_folder()))
    model_path = smile_frown_model(model, os.path.join(out, "smile_frown.npz"))
    folder = shared_data() / "photos"
    for name, image, landmarks in PHOTOS:
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        fit, texture = reconstruct_photo(folder / image, folder / landmarks, model=model, texture_size=1024)
        overlay(_native.reconstruct.read_image(str(folder / image)), fit, fit.vertices,
                os.path.join(out, f"{name}_overlay.png"))
        strip = name in args.strip.split(",")
        face, _, _ = blender_photo.build_face_from_photo(
            bpy.context, str(folder / image), vertices=fit.vertices, camera=fit.camera, texture=texture,
            mesh=model.ict.neutral, layout=texture_layout_of(model), model_path=model_path if strip else None,
            name=name, scale=SCALE, set_render_size=False)
        light_scene(scene)
        tmp = os.path.join(out, f"_{name}_frame.png")
        views = [render(scene, view_camera(face, yaw), tmp, args.samples) for yaw in YAWS]
        _native.reconstruct.write_png(os.path.join(out, f"{name}_views.png"), np.ascontiguousarray(np.hstack(views)))
        print(f"{name}: reprojection {fit.reprojection['all']['rms_px']:.2f} px; wrote {name}_overlay.png, "
              f"{name}_views.png", flush=True)
        if strip:
            prop = "facetensor_frowning_to_smiling"
            ui = face.id_properties_ui(prop).as_dict()
            front = view_camera(face, 0)
            frames = []
            for value in np.linspace(ui["min"], ui["max"], STRIP_STEPS):
                face[prop] = float(value)
                face.data.update()
                bpy.context.view_layer.update()
                frames.append(render(scene, front, tmp, args.samples))
            _native.reconstruct.write_png(os.path.join(out, f"{name}_strip.png"),
                                          np.ascontiguousarray(np.hstack(frames)))
            print(f"{name}: wrote {name}_strip.png (frowning -> smiling, {STRIP_STEPS} steps)", flush=True)
        if os.path.exists(tmp):
            os.remove(tmp)


if __name__ == "__main__":
    main()
