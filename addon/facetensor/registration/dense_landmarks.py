"""Dense landmarks for registration (the "dense-mediapipe" cue): mediapipe's 468-point face mesh,
found on a shaded render of the scan and lifted to 3D through the render's depth buffer.

1. ``render_view``: the scan z-buffered and shaded through a scaled-orthographic camera that frames
   it (native ``reconstruct.render_depth``: no texture needed; vertex colours are used when given);
   front on (``front``: default a face towards +z with +y up; for a scan in another orientation, the
   rows ``FRONT @ r.rotation.T`` of a first registration ``r``), optionally turned by a few degrees of yaw;
2. a 2D detector finds the 468 points on the image (``detect_face_mesh``: mediapipe 0.10.21, optional,
   ``pip install -r requirements-photo.txt``; any callable image -> (468, 2) pixels or None will do);
3. ``reconstruct.lift_points`` intersects each point's viewing ray with the triangle drawn under it,
   and rejects points off the mesh or at a depth discontinuity (a silhouette, a fold): NaN rows;
4. the points become landmarks on the ICT template's vertices through the map in
   ``data/mediapipe_ict.json`` (made once by ``scripts/map_mediapipe_to_ict.py``: the same render,
   detection and lifting on the ICT mean face, each point's nearest face-area vertex).

``registration_landmarks`` puts them beside the 68 (when there are any) as one landmark set for
``register_scan``/``register_subject``; the report's ``cues`` then lists "dense-mediapipe".
"""
from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import _native
from ..errors import InputError
from ..mediapipe_adapter import N_POINTS, FaceMesh
from .template import RegistrationTemplate

MAP_FILE = Path(__file__).resolve().parents[1] / "data" / "mediapipe_ict.json"
SET_NAME = "mediapipe"     # the template's landmark set of the mapped points (``with_dense_set``)
# Camera rows (right, down, forward) that look at a face whose front is +z and top +y (ICT's axes).
FRONT = np.diag([1.0, -1.0, -1.0])

Detector = Callable[[np.ndarray], np.ndarray | None]


@lru_cache(maxsize=1)
def mediapipe_map() -> tuple[np.ndarray, np.ndarray]:
    """(mediapipe point ids (L,), ICT template vertices (L,)): the mapped points, in mediapipe's order."""
    try:
        data = json.loads(MAP_FILE.read_text())
        ids = np.asarray(data["mediapipe"], np.int64)
        vertices = np.asarray(data["ict_vertex"], np.int64)
    except (OSError, ValueError, KeyError) as e:
        raise InputError(f"{MAP_FILE}: the mediapipe -> ICT map cannot be read ({e}); "
                         f"rebuild it with scripts/map_mediapipe_to_ict.py", path=str(MAP_FILE)) from None
    if ids.shape != vertices.shape or ids.ndim != 1 or len(np.unique(ids)) != len(ids) \
            or (ids.size and (ids.min() < 0 or ids.max() >= N_POINTS)):
        raise InputError(f"{MAP_FILE}: the map must pair distinct mediapipe ids in 0..{N_POINTS - 1} with "
                         f"template vertices", path=str(MAP_FILE))
    return ids, vertices


def view_rotation(front: np.ndarray = FRONT, yaw_degrees: float = 0.0) -> np.ndarray:
    """Camera rows for ``front`` (rows right, down, forward in the mesh's axes) with the head turned
    by ``yaw_degrees`` about the camera's vertical axis."""
    return np.asarray(front, np.float64) @ np.asarray(_native.core.axis_angle_rotation([0.0, 1.0, 0.0], yaw_degrees)).T


def framing_camera(vertices: np.ndarray, rotation: np.ndarray, size: int, fill: float = 0.8):
    """The scaled-orthographic camera along ``rotation`` that puts the mesh's projected bounding box
    in the middle of a ``size`` x ``size`` image, its longer side ``fill`` of the image."""
    xy = np.asarray(vertices, np.float64) @ np.asarray(rotation)[:2].T
    lo, hi = xy.min(0), xy.max(0)
    extent = float((hi - lo).max())
    if not extent > 0:
        raise InputError("render: the mesh has no extent in the image plane")
    s = fill * size / extent
    return _native.reconstruct.Camera(rotation, s, size / 2 - s * (lo + hi) / 2)


@dataclass
class View:
    """One render of the scan: the camera, the native render (image, depth, triangle), its yaw."""
    camera: object
    render: object
    yaw_degrees: float


def render_view(vertices: np.ndarray, triangles: np.ndarray, front: np.ndarray = FRONT, yaw_degrees: float = 0.0,
                size: int = 512, colours: np.ndarray | None = None, frame: np.ndarray | None = None) -> View:
    """The mesh shaded and z-buffered front on (``front``), turned by ``yaw_degrees``, framed on the
    vertices ``frame`` (indices; default all: a whole head is framed on its face)."""
    V = np.ascontiguousarray(vertices, np.float64)
    T = np.ascontiguousarray(triangles, np.int32)
    camera = framing_camera(V if frame is None else V[frame], view_rotation(front, yaw_degrees), size)
    o = _native.reconstruct.DepthRenderOptions()
    o.width = o.height = int(size)
    render = _native.reconstruct.render_depth(V, T, camera, colours, o)
    return View(camera, render, float(yaw_degrees))


def detect_face_mesh(image: np.ndarray) -> np.ndarray | None:
    """mediapipe's 468 face-mesh points (468, 2) in pixels on an RGB uint8 image, or None when it finds
    no face. Raises MediapipeMissing (an ImportError), saying how to install it, when mediapipe is missing."""
    with FaceMesh("dense landmarks") as mesh:
        return mesh.points(np.ascontiguousarray(image[:, :, :3], np.uint8))


@dataclass
class DenseLandmarks:
    """points : (468, 3) mediapipe's points on the mesh (its frame and units), NaN where not found;
    found : per view, how many points it lifted (None: no face detected); views : the renders."""
    points: np.ndarray
    found: list
    views: list

    @property
    def n_found(self) -> int:
        return int(np.isfinite(self.points).all(1).sum())


def dense_landmarks(vertices: np.ndarray, triangles: np.ndarray, front: np.ndarray = FRONT,
                    yaws: Sequence[float] = (0.0,), size: int = 512, colours: np.ndarray | None = None,
                    detector: Detector | None = None, agree_cm: float = 0.3, cm_per_unit: float = 1.0,
                    frame: np.ndarray | None = None) -> DenseLandmarks:
    """The 468 points on a mesh from renders at each yaw (degrees). The first view's points stand;
    a later view fills a point the first could not lift, and where both lifted it, their mean is kept
    when they lie within ``agree_cm`` of each other (else the first view's); ``cm_per_unit``: the
    mesh's units (1: cm, as the template and the lab's scans; 0.1: mm; 100: m). ``frame``: as ``render_view``."""
    detect = detector or detect_face_mesh
    if not cm_per_unit > 0:
        raise InputError(f"dense landmarks: cm_per_unit must be > 0, got {cm_per_unit}")
    agree = agree_cm / cm_per_unit  # in mesh units
    V = np.ascontiguousarray(vertices, np.float64)
    T = np.ascontiguousarray(triangles, np.int32)
    points = np.full((N_POINTS, 3), np.nan)
    found, views = [], []
    for k, yaw in enumerate(yaws):
        view = render_view(V, T, front, yaw, size, colours, frame)
        views.append(view)
        pixels = detect(np.asarray(view.render.image))
        if pixels is None:
            found.append(None)
            continue
        pixels = np.asarray(pixels, np.float64)
        if pixels.shape != (N_POINTS, 2):
            raise InputError(f"dense landmarks: the detector gave {pixels.shape}, not ({N_POINTS}, 2)")
        lifted = np.asarray(_native.reconstruct.lift_points(view.render, V, T, view.camera, pixels))
        ok = np.isfinite(lifted).all(1)
        found.append(int(ok.sum()))
        have = np.isfinite(points).all(1)
        if k == 0 or not have.any():
            points[ok] = lifted[ok]
            continue
        points[ok & ~have] = lifted[ok & ~have]
        both = ok & have
        close = both & (np.linalg.norm(np.where(both[:, None], points - lifted, np.inf), axis=1) <= agree)
        points[close] = 0.5 * (points[close] + lifted[close])
    return DenseLandmarks(points, found, views)


def with_dense_set(template: RegistrationTemplate) -> RegistrationTemplate:
    """``template`` with the landmark set ``SET_NAME``: the mapped mediapipe points' template vertices."""
    if SET_NAME in template.landmarks:
        return template
    _, vertices = mediapipe_map()
    if vertices.size and vertices.max() >= template.n_vertices:
        raise InputError(f"{MAP_FILE}: the map names template vertices up to {int(vertices.max())}, but "
                         f"{template.name} has {template.n_vertices}", path=str(MAP_FILE))
    return replace(template, landmarks={**template.landmarks, SET_NAME: vertices})


def registration_landmarks(template: RegistrationTemplate, dense: np.ndarray,
                           landmarks68: np.ndarray | None = None) -> tuple[RegistrationTemplate, np.ndarray, str]:
    """(template, points, landmark_set) for ``register_scan``: the dense points (468, 3, NaN where
    missing) on the mapped template vertices, after the 68 when given (set "ibug68+mediapipe")."""
    dense = np.asarray(dense, np.float64)
    if dense.shape != (N_POINTS, 3):
        raise InputError(f"dense landmarks must be ({N_POINTS}, 3), got {dense.shape}")
    t = with_dense_set(template)
    ids, _ = mediapipe_map()
    points = dense[ids]
    if landmarks68 is None:
        return t, points, SET_NAME
    name = f"ibug68+{SET_NAME}"
    t = replace(t, landmarks={**t.landmarks, name: np.r_[t.landmarks["ibug68"], t.landmarks[SET_NAME]]})
    return t, np.vstack([np.asarray(landmarks68, np.float64), points]), name
