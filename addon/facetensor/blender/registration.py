"""Registration in Blender: the template fitted to a scan object, as a new object.

``register_scan_object(scan_obj, landmarks_path)`` reads the scan object's
evaluated mesh (modifiers applied, object-local coordinates), runs
``facetensor.registration.register_scan`` and adds a new object on the template's
topology (its faces and UVs) at the scan's place (same ``matrix_world``, same
collections). The new object carries:

- ``ft_residual_mm``: a float point attribute, each vertex's distance to the
  cleaned scan surface in mm;
- ``ft_residual``: a colour point attribute showing it, blue (0 mm) to red
  (``RESIDUAL_RED_MM`` and above), the active colour attribute;
- ``facetensor_registration``: a custom property, a short JSON string of the
  report (units, errors in mm, seconds).

Nothing is left behind when a step fails: what was created is removed.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace

import bpy
import numpy as np

from .. import registration as _register
from ..colour_space import linear_to_srgb
from ..errors import InputError
from ..io.landmarks import LANDMARK_FILE_SETS
from ..io.landmarks import read_scan_landmarks as _read_scan_landmarks
from ..io.mesh import Mesh
from ..registration import colour as _colour
from ..registration.batch import RegisteredSet
from ..units import UNITS
from .objects import SCAN_COLOUR_ATTRIBUTE, check_mesh, mesh_to_object, remove_made

RESIDUAL_ATTRIBUTE = "ft_residual_mm"
COLOR_ATTRIBUTE = "ft_residual"
REPORT_PROPERTY = "facetensor_registration"
# The operators' choice of the points a landmark file holds (io.landmarks.LANDMARK_FILE_SETS).
LANDMARK_SET_ITEMS = [("auto", "Auto", "Tell the set by the number of points in the file")] + [
    (name, name, f"{count} points: {what}") for name, (count, what) in LANDMARK_FILE_SETS.items()]
RESIDUAL_RED_MM = 2.0  # residuals at or above this are fully red

class TemplateCache:
    """The default registration template: ``get()`` loads the ICT face-area template from
    ``$FACETENSOR_ICT`` on first use and keeps it (it takes seconds to build); ``put(template)``
    makes another one the default (a script or test that has one already); ``clear()``
    forgets it, so the next ``get()`` loads again (e.g. after ``FACETENSOR_ICT`` changed)."""

    def __init__(self, load=None):
        self._load = load or _register.ict_template
        self._template = None

    def get(self):
        if self._template is None:
            self._template = self._load()
        return self._template

    def put(self, template) -> None:
        self._template = template

    def clear(self) -> None:
        self._template = None


templates = TemplateCache()  # what the operators use when no template is given


def default_template():
    """The ICT face-area template, from ``templates`` (loaded once, then kept)."""
    return templates.get()


def scan_mesh(obj: bpy.types.Object, depsgraph=None, colours: bool = False) -> Mesh:
    """The object's evaluated mesh (modifiers and shape keys applied) as a Mesh, in
    object-local coordinates; with ``colours``, its scan colours too (``Mesh.colors``, from
    ``scan_colours``; None when it has none). Raises ValueError for a non-mesh or an empty mesh."""
    check_mesh(obj, "the scan", " (select the scan)" if obj is None else "")
    depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    me = ev.to_mesh()
    try:
        nv, nf, nl = len(me.vertices), len(me.polygons), len(me.loops)
        if nv == 0 or nf == 0:
            raise InputError(f"{obj.name}: the mesh has {nv} vertices and {nf} faces; a scan needs faces")
        co = np.empty(nv * 3, np.float32)
        me.vertices.foreach_get("co", co)
        idx = np.empty(nl, np.int32)
        me.loops.foreach_get("vertex_index", idx)
        start = np.empty(nf, np.int32)
        me.polygons.foreach_get("loop_start", start)
        total = np.empty(nf, np.int32)
        me.polygons.foreach_get("loop_total", total)
        rgb = _colour_attribute(me, idx) if colours else None
    finally:
        ev.to_mesh_clear()
    # Corners in face order (Blender keeps them so, but loop_start is the contract).
    order = np.argsort(start, kind="stable")
    start, total = start[order], total[order]
    offsets = np.zeros(nf + 1, np.int32)
    np.cumsum(total, out=offsets[1:])
    corners = np.concatenate([np.arange(s, s + t) for s, t in zip(start, total, strict=True)]) \
        if not np.array_equal(start, offsets[:-1]) else np.arange(nl)
    return Mesh(co.reshape(-1, 3).astype(np.float64), np.ascontiguousarray(idx[corners], np.int32), offsets,
                source=obj.name, colors=rgb)


def _colour_attribute(me, loop_vertex: np.ndarray) -> np.ndarray | None:
    """(n, 3) float32 RGB per vertex of ``me``, sRGB-encoded as in the scan's file (the same for every
    scan however it came in): its ``SCAN_COLOUR_ATTRIBUTE``, else its active colour attribute (not the
    residual view ``COLOR_ATTRIBUTE``); point or face-corner colours, corners averaged per vertex.
    None when it has no such attribute."""
    def usable(a):
        return (a is not None and a.name != COLOR_ATTRIBUTE and a.data_type in ("FLOAT_COLOR", "BYTE_COLOR")
                and a.domain in ("POINT", "CORNER"))

    attr = me.attributes.get(SCAN_COLOUR_ATTRIBUTE)
    colors = getattr(me, "color_attributes", None)
    if not usable(attr) and colors is not None:
        attr = colors.active_color
    if not usable(attr):
        return None
    rgba = np.empty(len(attr.data) * 4, np.float32)
    attr.data.foreach_get("color", rgba)  # scene-linear for both kinds (a byte colour is stored sRGB)
    rgb = linear_to_srgb(rgba.reshape(-1, 4)[:, :3])
    if attr.domain == "CORNER":
        rgb = _colour.corners_to_vertices(rgb, loop_vertex, len(me.vertices))
    return np.ascontiguousarray(rgb, np.float32)


def scan_colours(obj: bpy.types.Object, depsgraph=None) -> np.ndarray | None:
    """(n, 3) the scan object's per-vertex colours (see ``_colour_attribute``), or None."""
    return scan_mesh(obj, depsgraph, colours=True).colors


def read_scan_landmarks(path: str, scan_vertices: np.ndarray | None = None,
                        landmark_set: str = "auto") -> np.ndarray:
    """``facetensor.io.landmarks.read_scan_landmarks`` with Blender's //relative paths."""
    path = bpy.path.abspath(path) if path.startswith("//") else path
    return _read_scan_landmarks(path, scan_vertices, landmark_set)


def residual_colors(residuals_mm: np.ndarray, red_mm: float = RESIDUAL_RED_MM) -> np.ndarray:
    """(n, 4) float32 RGBA, blue at 0 mm to red at ``red_mm`` and above (NaN: grey)."""
    r = np.asarray(residuals_mm, np.float64)
    t = np.clip(np.nan_to_num(r, nan=0.0) / red_mm, 0.0, 1.0)
    rgba = np.empty((len(r), 4), np.float32)
    rgba[:, 0] = t
    rgba[:, 1] = 0.15 * (1.0 - np.abs(2.0 * t - 1.0))
    rgba[:, 2] = 1.0 - t
    rgba[:, 3] = 1.0
    rgba[~np.isfinite(r), :3] = 0.5
    return rgba


def _rounded(stats: dict) -> dict:
    return {k: round(v, 4) if isinstance(v, float) else v for k, v in stats.items()}


def short_report(report: dict) -> dict:
    """The few numbers worth keeping on the object (the full report is large)."""
    units = report.get("units", {})
    out = {"scan": report.get("scan"), "template": report.get("template"),
           "units": {k: units.get(k) for k in ("name", "cm_per_unit", "detected")}}
    if "initial_pose" in report:
        out["initial_pose"] = report["initial_pose"].get("method")
    if "landmark_error_mm" in report:
        out["landmark_error_mm"] = _rounded(report["landmark_error_mm"])
    sd = report.get("surface_distance_mm", {})
    out.update({f"surface_distance_mm_{part}": _rounded(sd[part]) for part in ("inliers", "all") if part in sd})
    if "inlier_fraction" in report:
        out["inlier_fraction"] = round(float(report["inlier_fraction"]), 4)
    if "seconds_total" in report:
        out["seconds"] = report["seconds_total"]
    # which cues placed the correspondence; a person's role and scale
    out.update({key: report[key] for key in ("cues", "subject") if key in report})
    if "pose" in report:  # template frame (cm) -> scan frame (cm): x = scale R y + t
        out["pose"] = {k: report["pose"][k] for k in ("scale", "rotation", "translation_cm") if k in report["pose"]}
    return out


def short_report_of(obj) -> dict:
    """The report stored on a registered object (empty if none)."""
    try:
        return json.loads(obj.get(REPORT_PROPERTY, "{}"))
    except (TypeError, ValueError):
        return {}


def _add_attributes(me, residuals_mm: np.ndarray) -> None:
    res = np.ascontiguousarray(residuals_mm, np.float32)
    attr = me.attributes.new(RESIDUAL_ATTRIBUTE, "FLOAT", "POINT")
    attr.data.foreach_set("value", res)
    col = me.attributes.new(COLOR_ATTRIBUTE, "FLOAT_COLOR", "POINT")
    col.data.foreach_set("color", residual_colors(res).ravel())
    colors = getattr(me, "color_attributes", None)  # 3.2+: the viewport shows the active one
    if colors is not None:
        try:
            colors.active_color = col
        except (AttributeError, TypeError):
            pass
        if hasattr(colors, "render_color_index"):
            try:
                colors.render_color_index = colors.active_color_index
            except (AttributeError, TypeError):
                pass


def register_scan_object(scan_obj: bpy.types.Object, landmarks_path: str | None = None,
                         units: str | None = None, template=None, name: str | None = None,
                         options=None, landmark_set: str = "auto") -> bpy.types.Object:
    """Register the template onto ``scan_obj``'s evaluated mesh; return the new object.

    ``landmarks_path``: optional file of the 68 iBUG points on the scan, in the
    scan object's local coordinates (see ``read_scan_landmarks``); ``units``:
    the scan's length unit ("mm", "cm", "m"; None detects it); ``template``: a
    RegistrationTemplate (default: ``default_template()``, kept in ``templates``); ``name``: the new
    object's (default "<scan>_registered"); ``options``: RegistrationOptions
    (``units`` overrides its field); ``landmark_set``: the landmark file's points ("ibug68",
    "ibug51" or "auto" by their count). Raises ValueError / OSError before
    anything is created for bad input; on any failure later, what was created
    is removed before the exception propagates."""
    if units is not None and units not in UNITS:
        raise InputError(f"units={units!r}: use one of {', '.join(UNITS)}, or None to detect them")
    mesh = scan_mesh(scan_obj)
    points = read_scan_landmarks(landmarks_path, mesh.vertices, landmark_set) if landmarks_path else None
    template = default_template() if template is None else template
    options = options or _register.RegistrationOptions()
    if units is not None:
        options = replace(options, units=units)
    result = _register.register_scan(mesh, template, points, options)
    return _registered_object(scan_obj, template, result, name)


def _registered_object(scan_obj, template, result, name: str | None = None) -> bpy.types.Object:
    """A new object on the template's topology at ``result``'s vertices, placed and collected as
    ``scan_obj``, with the residual attributes and the short report; nothing is left on failure."""
    out_mesh = template.mesh.with_vertices(result.vertices, source=f"{scan_obj.name} (registered)")
    collections = list(scan_obj.users_collection) or [bpy.context.scene.collection]
    obj = None
    try:
        obj = mesh_to_object(out_mesh, name or f"{scan_obj.name}_registered", collections[0])
        obj.matrix_world = scan_obj.matrix_world.copy()
        for extra in collections[1:]:
            extra.objects.link(obj)
        _add_attributes(obj.data, result.residuals_mm)
        obj[REPORT_PROPERTY] = json.dumps(short_report(result.report), separators=(",", ":"))
    except BaseException:
        if obj is not None:
            remove_made(_made_by(obj))
        raise
    return obj


def _made_by(obj) -> list:
    """What ``_registered_object`` made for ``obj``, for ``remove_made``: the object, then its mesh."""
    return [(bpy.data.objects, obj), (bpy.data.meshes, obj.data)]


def register_subject_objects(scan_objs, neutral_obj: bpy.types.Object, units: str | None = None,
                             template=None, options=None, colour_weight: float = 0.0,
                             progress=None) -> list:
    """Register one person's scan objects consistently (``facetensor.registration.register_subject``:
    the identity and scale from ``neutral_obj``, held over the others; pose, expression and residual
    per scan); return the new objects, one per scan in ``scan_objs``' order, each as
    ``register_scan_object`` makes it (its report has the subject's role and the cues used).

    ``colour_weight`` > 0 (cm per unit colour, e.g. 1): the colour cue, from every scan's colours
    (``scan_colours``); ``progress(done, total)`` after each scan. Landmark-free. Raises ValueError
    before anything is created for bad input (fewer than two scans, the neutral not among them, the
    same object twice, a scan without colours when the cue is asked for); on any failure later, every
    object it made is removed before the exception propagates."""
    scans = list(scan_objs)
    if len(scans) < 2:
        raise InputError(f"a person's scans: select at least two scan objects, got {len(scans)}")
    if len({o.name for o in scans}) != len(scans):
        raise InputError("a person's scans: the same object is selected twice")
    if neutral_obj not in scans:
        raise InputError(f"the neutral scan {getattr(neutral_obj, 'name', neutral_obj)!r} is not among the scans")
    if units is not None and units not in UNITS:
        raise InputError(f"units={units!r}: use one of {', '.join(UNITS)}, or None to detect them")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    meshes = [scan_mesh(o, depsgraph, colours=colour_weight > 0) for o in scans]
    if colour_weight > 0:
        bare = [o.name for o, m in zip(scans, meshes, strict=True) if m.colors is None]
        if bare:
            raise InputError(f"the colour cue needs every scan's colours; {', '.join(bare)} "
                             f"{'has' if len(bare) == 1 else 'have'} no usable colour attribute (a point or "
                             f"face-corner colour: {SCAN_COLOUR_ATTRIBUTE!r}, else the active one)")
    template = default_template() if template is None else template
    options = replace(options or _register.RegistrationOptions(), colour_weight=float(colour_weight))
    if units is not None:
        options = replace(options, units=units)
    results = _register.register_subject(meshes, template, None, options, neutral=scans.index(neutral_obj),
                                         progress=progress)
    made = []
    try:
        for scan_obj, result in zip(scans, results, strict=True):
            made.append(_registered_object(scan_obj, template, result))
    except BaseException:
        remove_made([pair for obj in made for pair in _made_by(obj)])
        raise
    return made


def register_dataset_objects(data: str, out: str, workers: int | None = None, scheduler: str | None = None,
                             units: str | None = None, collection_name: str = "facetensor_registered",
                             log=print) -> list:
    """Register every scan of a data set (``facetensor.io.dataset`` layout) and add one object
    per registered face (template topology, the template's frame, laid out in a row) to a new
    collection; the registered set is written to ``out`` (.npz), for the models.

    The batch runs as ``python -m facetensor register`` in a child process of plain Python
    (Blender's own interpreter, ``sys.executable``), because its worker processes must import
    the package by a plain name (an extension lives under ``bl_ext.*``). Progress lines go to
    ``log``. Raises RuntimeError naming the data set if the batch fails; nothing is added then."""

    package_dir = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if os.path.basename(package_dir) != "facetensor":
        raise RuntimeError(f"{package_dir}: the add-on folder must be named 'facetensor' for the batch")
    cmd = [sys.executable, "-m", "facetensor", "register", "--data", data, "--out", out]
    for flag, value in (("--workers", workers), ("--scheduler", scheduler), ("--units", units)):
        if value is not None:
            cmd += [flag, str(value)]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.path.dirname(package_dir)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    for line in proc.stdout:
        lines.append(line.rstrip())
        log(line.rstrip())
    if proc.wait() != 0:
        raise RuntimeError(f"registering {data} failed: " + " | ".join(lines[-5:]))
    result = RegisteredSet.load(out)
    if result.template_mesh is None:
        raise RuntimeError(f"{out}: the registered set has no template mesh")
    collection = bpy.data.collections.new(collection_name)
    bpy.context.scene.collection.children.link(collection)
    objects = []
    width = float(np.ptp(result.faces[0][:, 0])) * 1.2
    for i, path in enumerate(result.files):
        mesh = result.template_mesh.with_vertices(result.faces[i].astype(np.float64), source=path)
        obj = mesh_to_object(mesh, os.path.splitext(os.path.basename(path))[0], collection)
        obj.location.x = i * width
        _add_attributes(obj.data, result.residual_mm[i])
        obj[REPORT_PROPERTY] = json.dumps(short_report(result.reports[i]), separators=(",", ":"))
        objects.append(obj)
    return objects
