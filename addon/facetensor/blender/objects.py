"""Between Mesh arrays and Blender mesh objects, in bulk (foreach_get/set)."""
from __future__ import annotations

import json

import bpy
import numpy as np

from ..colour_space import srgb_to_linear
from ..errors import InputError
from ..io.mesh import Mesh, clean_faces

# JSON: what clean_faces removed before the mesh was built (a record, as _facetensor_controls: not a
# control's facetensor_* property); set only when something was removed.
CLEANING_PROPERTY = "_facetensor_import_cleaning"
# A scan's own colours per vertex (the file's vertex colours, or its texture sampled per vertex):
# what the colour cue of a person's registration reads.
SCAN_COLOUR_ATTRIBUTE = "scan_colour"


def mesh_to_object(mesh: Mesh, name: str, collection=None, scale: float = 1.0) -> bpy.types.Object:
    """A new mesh object with ``mesh``'s vertices (order kept), faces, UVs and colours (as the point
    colour attribute ``SCAN_COLOUR_ATTRIBUTE``)."""
    me = bpy.data.meshes.new(name)
    try:
        me.vertices.add(mesh.n_vertices)
        me.vertices.foreach_set("co", mesh.vertices.astype(np.float32).ravel())
        me.loops.add(mesh.face_indices.size)
        me.loops.foreach_set("vertex_index", mesh.face_indices.astype(np.int32))
        me.polygons.add(mesh.n_faces)
        me.polygons.foreach_set("loop_start", mesh.face_offsets[:-1].astype(np.int32))
        if bpy.app.version < (3, 6, 0):  # later versions derive loop_total from loop_start
            me.polygons.foreach_set("loop_total", mesh.face_sizes().astype(np.int32))
        if mesh.uvs is not None:
            me.uv_layers.new(name="UVMap").data.foreach_set("uv", mesh.uvs.astype(np.float32).ravel())
        me.polygons.foreach_set("use_smooth", np.ones(mesh.n_faces, bool))
        if mesh.colors is not None:  # a file's colours are sRGB; Blender's float colours are linear
            rgba = np.ones((mesh.n_vertices, 4), np.float32)
            rgba[:, :3] = srgb_to_linear(mesh.colors)
            me.attributes.new(SCAN_COLOUR_ATTRIBUTE, "FLOAT_COLOR", "POINT").data.foreach_set("color", rgba.ravel())
        me.update(calc_edges=True)
        if me.validate(verbose=False):
            raise InputError(f"{mesh.source or name}: Blender found invalid geometry in the mesh", mesh.source or None)
        obj = bpy.data.objects.new(name, me)
    except Exception:
        bpy.data.meshes.remove(me)
        raise
    obj.scale = (scale, scale, scale)
    (collection or bpy.context.scene.collection).objects.link(obj)
    return obj


def cleaned_mesh_object(mesh: Mesh, name: str, collection=None,
                        scale: float = 1.0) -> tuple[bpy.types.Object, dict[str, int]]:
    """``mesh_to_object`` of ``mesh`` without the duplicate and degenerate faces and unused vertices
    Blender would refuse or that bound no surface (``io.mesh.clean_faces``), and what was removed,
    also kept as JSON in the object's ``_facetensor_import_cleaning`` property when anything was. A
    clean mesh is built as it is (vertex order kept, which the models need)."""
    cleaned, removed = clean_faces(mesh)
    obj = mesh_to_object(cleaned, name, collection, scale)
    if any(removed.values()):
        obj[CLEANING_PROPERTY] = json.dumps(removed, separators=(",", ":"))
    return obj, removed


def remove_made(made) -> None:
    """Undo what a failed operation made: ``made`` lists (bpy.data collection, data-block) in the
    order made; blocks already gone with another (an object's mesh) are passed over."""
    for collection, block in made:
        try:
            collection.remove(block)
        except (ReferenceError, RuntimeError):
            pass


def check_mesh(obj, what: str, hint: str = "") -> None:
    """Refuse anything but a mesh object: "<what>: need a mesh object, got <its name and type>"."""
    if obj is None or getattr(obj, "type", None) != "MESH":
        got = "nothing" if obj is None else f"{getattr(obj, 'name', obj)!r} ({str(getattr(obj, 'type', '?')).lower()})"
        raise InputError(f"{what}: need a mesh object, got {got}{hint}")


def select_only(context, obj) -> None:
    """``obj`` selected and active, nothing else selected: how an operator hands over what it made."""
    for o in context.view_layer.objects.selected:
        o.select_set(False)
    obj.select_set(True)
    context.view_layer.objects.active = obj


def base_coordinates(obj: bpy.types.Object) -> np.ndarray:
    """(n, 3) float32 rest positions: the reference shape key if any, else the vertices."""
    me = obj.data
    src = me.shape_keys.reference_key.data if me.shape_keys else me.vertices
    co = np.empty(len(me.vertices) * 3, np.float32)
    src.foreach_get("co", co)
    return co.reshape(-1, 3)


def evaluated_coordinates(obj: bpy.types.Object, depsgraph=None) -> np.ndarray:
    """(n, 3) float32 positions after shape keys, drivers and modifiers."""
    depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    me = ev.to_mesh()
    try:
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
    finally:
        ev.to_mesh_clear()
    return co.reshape(-1, 3)


def fcurves_of(action) -> list:
    """An action's F-curves, in Blender 3.x (action.fcurves) and 5.0 (layered actions: the
    channelbags of its layers' strips)."""
    if hasattr(action, "fcurves") and not hasattr(action, "layers"):
        return list(action.fcurves)
    out = []
    for layer in getattr(action, "layers", []):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", []):
                out.extend(bag.fcurves)
    if not out and hasattr(action, "fcurves"):
        out = list(action.fcurves)
    return out


def remove_fcurve(action, fc) -> None:
    for layer in getattr(action, "layers", []):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", []):
                if any(f == fc for f in bag.fcurves):
                    bag.fcurves.remove(fc)
                    return
    action.fcurves.remove(fc)
