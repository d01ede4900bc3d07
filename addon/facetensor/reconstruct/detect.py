"""Automatic landmarks (optional): mediapipe's face mesh (468 points) mapped to the iBUG 68.

mediapipe runs through ``facetensor.mediapipe_adapter`` (optional: ``pip install -r
requirements-photo.txt``); without it, ``detect_landmarks`` raises ``MediapipeMissing`` (an InputError
and an ImportError) that says so.

The mapping (``MEDIAPIPE_TO_IBUG68``): for each iBUG point, the face-mesh vertex with the same
anatomical meaning, read from the face mesh's own named contours (mediapipe's
``face_mesh_connections``: FACEMESH_FACE_OVAL for the outline, _LEFT/_RIGHT_EYEBROW, _EYE, _LIPS,
and the nose ridge 168-197-5-4 with the nostril base 75-97-2-326-305):
- outline 0-16: 17 of the face oval's 36 vertices, from the subject's right temple (127) down
  the cheek to the chin (152) and up the other side (356), spaced as iBUG's outline points are
  (the temple points are where the oval meets the ears' height);
- brows 17-26: the upper edge of each brow, outer to inner then inner to outer;
- eyes 36-47: the eye contour's corners (33/133, 362/263) and the two upper and two lower lid
  vertices at a third and two thirds along the lid, in iBUG's order (clockwise from the outer
  corner in the image);
- mouth 48-67: the lip contours' corners (61/291, 78/308), the cupid's bow and the points between.
The same list is the one commonly published for this conversion (e.g. in DECA-style crops); the
outline points are the least exact part: iBUG's outline is the visible jaw, the face oval is a fixed
ring of mesh vertices.
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import NoFaceFound
from ..mediapipe_adapter import FaceMesh, read_rgb

MEDIAPIPE_TO_IBUG68 = (
    127, 234, 93, 132, 58, 136, 150, 176, 152, 400, 379, 365, 288, 361, 323, 454, 356,  # outline 0-16
    70, 63, 105, 66, 107,                   # subject's right brow 17-21
    336, 296, 334, 293, 300,                # left brow 22-26
    168, 197, 5, 4,                         # nose ridge 27-30
    75, 97, 2, 326, 305,                    # nostril base 31-35
    33, 160, 158, 133, 153, 144,            # right eye 36-41
    362, 385, 387, 263, 373, 380,           # left eye 42-47
    61, 39, 37, 0, 267, 269, 291, 405, 314, 17, 84, 181,  # outer lips 48-59
    78, 82, 13, 312, 308, 317, 14, 87,      # inner lips 60-67
)
NEEDED_BY, OTHERWISE = "automatic landmarks", ", or give a landmark file"  # the missing-mediapipe message


def detect_landmarks(image_path: str | os.PathLike, crop_margin: float = 0.5) -> np.ndarray:
    """(68, 2) iBUG landmarks in pixels found by mediapipe's face mesh; when the short-range detector
    misses a small face, the search is repeated on centred crops of half and a quarter of the image.
    Raises MediapipeMissing when mediapipe is not installed, NoFaceFound naming the image when no face is
    found."""
    path = os.fspath(image_path)
    pixels = read_rgb(path, NEEDED_BY, OTHERWISE)
    h, w = pixels.shape[:2]
    with FaceMesh(NEEDED_BY, OTHERWISE) as mesh:
        for fraction in (1.0, 0.5, 0.25):
            cw, ch = int(w * fraction), int(h * fraction)
            x0, y0 = (w - cw) // 2, (h - ch) // 2
            points = mesh.points(pixels[y0:y0 + ch, x0:x0 + cw])
            if points is not None:
                return points[list(MEDIAPIPE_TO_IBUG68)] + (x0, y0)
    raise NoFaceFound(f"{path}: mediapipe found no face (also in centred crops); give a landmark file", path)
