"""Photos with known answers for the shape fit (issue 12's measurement, not shipped).

``synthetic_photo`` composes an ICT face of known identity and expression, turns it by a known
yaw/pitch/roll, and projects its landmarks with a scaled-orthographic (or pinhole) camera into an
image of a given size: the inner 51 landmarks are their fixed vertices, the jaw outline (0-16) the
face's silhouette along each outline row as that camera sees it (what a person marking the photo
clicks), all perturbed by Gaussian pixel noise. ``face_error_mm`` is the 3D error over the face area
after a similarity alignment, the measure of docs/photo.md.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facetensor import _native
from facetensor.data.ict import FACE_AREA
from facetensor.reconstruct.fit import JAW, PhotoModel

_R = _native.reconstruct
FRONTAL = np.diag([1.0, -1.0, -1.0])  # model +z towards the camera, +y up; image v down


@dataclass
class SyntheticPhoto:
    points: np.ndarray          # (68, 2) pixels, noisy
    clean: np.ndarray           # (68, 2) without noise
    camera: object              # _native.reconstruct.Camera
    vertices: np.ndarray        # (n, 3) the true face, model frame
    identity: np.ndarray
    expression: np.ndarray
    image_size: tuple


def head_rotation(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """The camera rotation of a head turned by these angles (degrees; head_angles' inverse)."""
    H = _native.core.euler_rotation(np.array([pitch, yaw, roll], np.float64), "xyz")
    return FRONTAL @ H


def silhouette_vertices(model: PhotoModel, vertices: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(68,) the landmark vertices with the jaw outline moved to the occluding contour of ``vertices``
    (its own normals) seen by R: along each outline row, the vertex farthest out among those seen
    edge-on (|cos| of normal to view <= the rows' grazing_cosine), else among those facing the camera."""
    contour = model.contour(np.ones(68, bool))
    normals = _native.register.vertex_normals(np.ascontiguousarray(vertices, np.float64), model.triangles)
    out = model.landmarks68.copy()
    for l in JAW:
        row = np.asarray(contour.candidates[l], np.int64)
        if row.size == 0:
            continue
        d = (R @ np.asarray(contour.outward)[l])[:2]
        d /= np.linalg.norm(d)
        reach = (vertices[row] @ R.T)[:, :2] @ d
        view = normals[row] @ R[2]
        grazing = np.abs(view) <= contour.grazing_cosine
        pool = grazing if grazing.any() else view < 0
        if pool.any():
            out[l] = row[pool][np.argmax(reach[pool])]
    return out


def synthetic_photo(model: PhotoModel, rng: np.random.Generator, *, yaw: float = 0.0, pitch: float = 0.0,
                    roll: float = 0.0, noise_px: float = 0.0, identity_sd: float = 1.0,
                    expression: np.ndarray | None = None, image_size=(800, 800), face_px: float = 300.0,
                    focal: float | None = None) -> SyntheticPhoto:
    """A face with N(0, identity_sd²) identity weights and the given expression weights (default
    neutral), its landmarks projected to fill ``face_px`` pixels across the eyes' outer corners'
    distance x 2.5 (a face about that wide) in the image's centre."""
    ict = model.ict
    c = rng.normal(0.0, identity_sd, ict.n_identity)
    e = np.zeros(ict.n_expression) if expression is None else np.asarray(expression, np.float64)
    V = ict.compose(c, e)
    R = head_rotation(yaw, pitch, roll)
    lm = silhouette_vertices(model, V, R)
    X = V[lm]
    width_cm = 2.5 * np.linalg.norm(V[model.landmarks68[36]] - V[model.landmarks68[45]])
    s = face_px / width_cm
    centre = np.array(image_size, np.float64) / 2
    if focal is None:
        camera = _R.Camera(R, s, centre - s * (R[:2] @ X.mean(0)))
    else:
        depth = focal / s
        camera = _R.Camera(R, t=np.array([0, 0, depth]) - R @ X.mean(0), perspective=True, focal=focal,
                           principal_point=centre)
    clean = camera.project(X)
    points = clean + rng.normal(0.0, noise_px, clean.shape) if noise_px > 0 else clean.copy()
    return SyntheticPhoto(points, clean, camera, V, c, e, tuple(image_size))


def face_error_mm(fitted: np.ndarray, truth: np.ndarray, n_vertices: int = FACE_AREA) -> float:
    """Mean per-vertex distance in mm over the face area after the similarity alignment of the fitted
    face onto the truth (model units cm)."""
    a = np.ascontiguousarray(fitted[:n_vertices], np.float64)
    b = np.ascontiguousarray(truth[:n_vertices], np.float64)
    T = _native.register.procrustes(a, b, True).transform
    return float(np.linalg.norm(T.apply(a) - b, axis=1).mean() * 10.0)
