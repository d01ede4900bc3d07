"""Face from Photo in Blender: the textured face, a camera that sees it as the photo did (with
the photo as its background), and controls from a model file, in one step.

``face_from_photo`` runs ``facetensor.reconstruct.reconstruct_photo`` (the fit and the bake, the
same function as ``python -m facetensor reconstruct``) and then ``build_face_from_photo``, which
also takes any ``vertices`` (n x 3 on ICT's topology) and ``camera`` directly.
"""
from __future__ import annotations

import os
from typing import Any

import bpy
import numpy as np
from mathutils import Matrix

from .. import _native
from ..colour_space import srgb_to_linear
from ..reconstruct import texture as _texture
from ..reconstruct.pipeline import photo_model, reconstruct_photo, texture_layout_of
from .controls import add_controls_from_file
from .objects import mesh_to_object, remove_made

CAMERA_DISTANCE = 100.0  # model units (cm) in front of the nearest point, for the orthographic camera


def face_from_photo(context, image_path: str, landmarks_path: str | None = None, options=None, *,
                    landmarks: np.ndarray | None = None, landmarks_source: str = "",
                    model_path: str | None = None, name: str | None = None, size: int = 1024,
                    scale: float = 0.01, ict_path: str | None = None, set_render_size: bool = True,
                    landmark_set: str = "auto"):
    """Face from Photo: ``reconstruct.reconstruct_photo`` (the fit and the bake, as the command
    line runs them; from the landmark file (``landmark_set``: its points, "ibug68", "ibug51" or
    "auto" by their count), or the ``landmarks`` points (markers placed by hand,
    ``photo_marks.read_marks``), or else detected), then the scene's objects. Returns (face,
    camera object, fit, texture report); the scene is untouched on failure."""
    image_path = bpy.path.abspath(image_path)
    fit, texture = reconstruct_photo(image_path, bpy.path.abspath(landmarks_path) if landmarks_path else None,
                                     options, landmarks=landmarks, landmarks_source=landmarks_source,
                                     ict_path=ict_path, texture_size=size, landmark_set=landmark_set)
    model = photo_model(ict_path)  # the one reconstruct_photo used
    face, cam, report = build_face_from_photo(context, image_path, vertices=fit.vertices, camera=fit.camera,
                                              texture=texture, mesh=model.ict.neutral,
                                              layout=texture_layout_of(model), model_path=model_path, name=name,
                                              size=size, scale=scale, ict_path=ict_path,
                                              set_render_size=set_render_size)
    face["facetensor_photo_reprojection_px"] = float(fit.reprojection["all"]["rms_px"])
    return face, cam, fit, report


def _image_datablock(name: str, pixels: np.ndarray) -> bpy.types.Image:
    """A packed float image (Blender's rows run bottom-up; ours top-down)."""
    h, w = pixels.shape[:2]
    rgba = np.ones((h, w, 4), np.float32)
    rgba[..., : pixels.shape[2]] = pixels
    image = bpy.data.images.new(name, w, h, alpha=False)
    image.pixels.foreach_set(rgba[::-1].ravel())
    image.pack()
    return image


def _material(name: str, image) -> bpy.types.Material:
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):  # node trees are always on from 5.0
        mat.use_nodes = True
    nodes = mat.node_tree.nodes
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    if image is not None:
        tex = nodes.new("ShaderNodeTexImage")
        tex.image = image
        tex.extension = "EXTEND"
        mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 0.6
    return mat


def _camera_object(name: str, camera, vertices: np.ndarray, width: int, height: int, scale: float):
    """A Blender camera matching the fit's (scaled-orthographic or perspective) camera."""
    R = np.asarray(camera.R, float)
    data = bpy.data.cameras.new(name)
    obj = bpy.data.objects.new(name, data)
    # Blender's camera looks down its local -Z with +Y up; the fit's camera axes are x right,
    # y down, z forward: local (X, Y, Z) = (x, -y, -z), in model axes the rows of R.
    basis = np.column_stack([R[0], -R[1], -R[2]])
    big = max(width, height)
    if camera.perspective:
        centre = -R.T @ np.asarray(camera.t, float)
        data.type = "PERSP"
        data.sensor_fit = "HORIZONTAL" if width >= height else "VERTICAL"
        data.sensor_width = data.sensor_height = 36.0
        data.lens = float(camera.focal) / big * 36.0
        data.shift_x = -(float(camera.principal_point[0]) - width / 2) / big
        data.shift_y = (float(camera.principal_point[1]) - height / 2) / big
    else:
        s = float(camera.s)
        t = np.asarray(camera.t, float)[:2]
        depth = (vertices @ R.T)[:, 2].min() - CAMERA_DISTANCE
        centre = R.T @ np.array([(width / 2 - t[0]) / s, (height / 2 - t[1]) / s, depth])
        data.type = "ORTHO"
        data.ortho_scale = big / s * scale
    data.clip_start = 0.01
    data.clip_end = 10 * CAMERA_DISTANCE * scale + 100
    matrix = np.eye(4)
    matrix[:3, :3] = basis
    matrix[:3, 3] = centre * scale
    obj.matrix_world = Matrix(matrix.tolist())  # rows (a plain nested list would be read as columns)
    return obj


def build_face_from_photo(context, image_path: str, *, vertices: np.ndarray, camera: Any,
                          model_path: str | None = None, name: str | None = None, size: int = 1024,
                          scale: float = 0.01, ict_path: str | None = None, set_render_size: bool = True,
                          texture: _texture.FaceTexture | None = None, mesh=None, layout=None):
    """The textured face object, its camera (the photo as its background) and, with
    ``model_path``, its controls; returns (face, camera object, texture report). ``texture``
    (with its ``mesh`` and ``layout``): the bake already made, else it is baked here. Everything is
    checked and computed before the scene is touched, and removed again if a later step fails."""
    image_path = bpy.path.abspath(image_path)
    vertices = np.asarray(vertices, np.float64)
    if mesh is None or layout is None:
        mesh, layout = _texture.ict_mesh_and_layout(len(vertices), ict_path)
    if texture is None:
        photo = _native.reconstruct.read_image(image_path)  # errors name the file
        texture = _texture.texture_face(vertices, layout, camera, photo, size=size)
    result = texture
    name = name or os.path.splitext(os.path.basename(image_path))[0]
    width, height = result.image_size

    made = []  # (collection of bpy.data, datablock) to remove on failure
    scene = context.scene
    old_resolution = (scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage)
    try:
        albedo = _image_datablock(f"{name}_albedo", result.albedo)
        made.append((bpy.data.images, albedo))
        face_mat = _material(f"{name}_face", albedo)
        made.append((bpy.data.materials, face_mat))
        rest_mat = _material(f"{name}_rest", None)
        made.append((bpy.data.materials, rest_mat))
        bsdf = next(n for n in rest_mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
        rgb = srgb_to_linear(result.fill_albedo)
        bsdf.inputs["Base Color"].default_value = (*map(float, rgb), 1.0)
        obj = mesh_to_object(mesh.with_vertices(vertices), name, context.collection, scale)
        made.append((bpy.data.meshes, obj.data))
        made.insert(0, (bpy.data.objects, obj))
        obj.data.materials.append(face_mat)
        obj.data.materials.append(rest_mat)
        obj.data.polygons.foreach_set("material_index", np.where(layout.textured_faces, 0, 1).astype(np.int32))
        obj["facetensor_photo"] = image_path
        cam = _camera_object(f"{name}_camera", camera, vertices, width, height, scale)
        made.insert(0, (bpy.data.objects, cam))
        made.append((bpy.data.cameras, cam.data))
        context.collection.objects.link(cam)
        background = bpy.data.images.load(image_path, check_existing=True)
        if background.users == 0:
            made.append((bpy.data.images, background))
        cam.data.show_background_images = True
        bg = cam.data.background_images.new()
        bg.image = background
        bg.frame_method = "FIT"
        bg.alpha = 1.0
        if set_render_size:
            scene.render.resolution_x, scene.render.resolution_y = width, height
            scene.render.resolution_percentage = 100
        if model_path:
            add_controls_from_file(obj, bpy.path.abspath(model_path))
        scene.camera = cam
        context.view_layer.update()
    except BaseException:
        remove_made(made)
        scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = old_resolution
        raise
    return obj, cam, {**result.report(),
                      "lighting": result.lighting.report() if result.lighting is not None else None}
