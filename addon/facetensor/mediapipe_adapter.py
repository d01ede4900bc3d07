"""mediapipe's face mesh (optional): the one place facetensor imports and runs it.

mediapipe 0.10.21 (Apache 2.0) is the last release whose cp311 wheel ships the face-mesh models; it
runs offline. Install it with ``pip install -r requirements-photo.txt``; without it every entry here
raises ``MediapipeMissing``, saying what needed it and how to install it. Its users:
``reconstruct.detect`` (the iBUG 68 on a photo) and ``registration.dense_landmarks`` (the 468 points
on renders of a scan).
"""
from __future__ import annotations

import os

import numpy as np

from .errors import MediapipeMissing

REQUIREMENT = "mediapipe==0.10.21"
N_POINTS = 468  # the face mesh without the iris refinement


def import_mediapipe(needed_by: str, otherwise: str = ""):
    """The mediapipe module, or MediapipeMissing: "{needed_by} need mediapipe, which is not installed:
    pip install ... (requirements-photo.txt){otherwise}"."""
    try:
        import mediapipe  # optional: imported when first needed, so the add-on runs without it
    except ImportError:
        raise MediapipeMissing(f"{needed_by} need mediapipe, which is not installed: pip install "
                               f"{REQUIREMENT} (requirements-photo.txt){otherwise}") from None
    return mediapipe


def read_rgb(path: str | os.PathLike, needed_by: str, otherwise: str = "") -> np.ndarray:
    """The image at ``path`` as contiguous RGB uint8 pixels (h, w, 3), read by mediapipe's own reader
    (grey images get three equal channels, an alpha channel is dropped)."""
    mp = import_mediapipe(needed_by, otherwise)
    pixels = np.asarray(mp.Image.create_from_file(os.fspath(path)).numpy_view())
    if pixels.ndim == 2:
        pixels = np.repeat(pixels[:, :, None], 3, axis=2)
    return np.ascontiguousarray(pixels[:, :, :3])


class FaceMesh:
    """mediapipe's face mesh for still images, one face; a context manager that frees its graph.
    ``points(pixels)``: the 468 points (468, 2) in pixels of that image, or None when no face is found."""

    def __init__(self, needed_by: str, otherwise: str = ""):
        mp = import_mediapipe(needed_by, otherwise)
        self._mesh = mp.solutions.face_mesh.FaceMesh(static_image_mode=True, max_num_faces=1)

    def __enter__(self) -> FaceMesh:
        return self

    def __exit__(self, *exc) -> None:
        self._mesh.close()

    def points(self, pixels: np.ndarray) -> np.ndarray | None:
        """(468, 2) float64 pixels (x right, y down) on the RGB ``pixels`` (h, w, 3), or None: no face."""
        pixels = np.ascontiguousarray(pixels)
        h, w = pixels.shape[:2]
        found = self._mesh.process(pixels)
        if not found.multi_face_landmarks:
            return None
        lm = found.multi_face_landmarks[0].landmark
        return np.array([[lm[i].x * w, lm[i].y * h] for i in range(N_POINTS)], np.float64)
