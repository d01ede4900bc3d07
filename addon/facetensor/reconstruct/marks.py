"""Landmarks placed by hand on the photo (issue 12's primary path, as in the paper): the bpy-free
half of Blender's photo markers (``blender/photo_marks.py``).

- ``marker_name`` / ``landmark_group``: markers are named by iBUG index and group (``30_nose``);
- ``ImagePlane``: where a photo lies in the frame of the Blender image empty that shows it, and
  the exact map between that plane and the fit's pixels (x right, y down, the image's top-left
  corner at (0, 0), its bottom-right at (width, height));
- ``mean_face_landmarks``: the model's mean face seen from the front and placed in the middle of
  the photo, the markers' start when no detector is at hand, so that they only need nudging;
- ``write_image_landmarks``: the points as an iBUG ``.pts`` (all 68 present) or a ``.json`` list
  (``null`` for a missing point), both read back by ``io.landmarks.read_image_landmarks``.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from ..errors import InputError
from ..io.landmarks import IBUG68_GROUPS, IBUG68_POINTS
from ..io.npz import atomic_file

# iBUG index -> its group's name (jaw, left_eyebrow, ...: the image's left, as menpo names them)
LANDMARK_GROUPS = tuple(name for name, size, _ in IBUG68_GROUPS for _ in range(size))
MEAN_FACE_HEIGHT = 0.5  # the mean face's landmarks span this fraction of the photo's height ...
MEAN_FACE_WIDTH = 0.6   # ... or of its width, whichever is smaller


def landmark_group(index: int) -> str:
    return LANDMARK_GROUPS[index]


def marker_name(index: int) -> str:
    """``"30_nose"``: the iBUG index (two digits, so that markers sort in order) and its group."""
    return f"{index:02d}_{LANDMARK_GROUPS[index]}"


@dataclass(frozen=True)
class ImagePlane:
    """A ``width`` x ``height`` photo drawn as Blender draws an image empty, in the empty's own
    frame (x right, y up, z out of the image): the longer side (after the pixel aspect) is
    ``display_size`` long and the lower-left corner sits at ``offset`` times the drawn size
    (Blender's default (-0.5, -0.5) centres it). Blender's overlay (``overlay_image``) scales its
    unit quad by ``image_aspect * 0.5 * empty_drawsize`` and moves it by ``ima_ofs * 2 + 1`` of
    that: the same rectangle."""
    width: int
    height: int
    display_size: float = 1.0
    offset: Tuple[float, float] = (-0.5, -0.5)
    pixel_aspect: Tuple[float, float] = (1.0, 1.0)

    def __post_init__(self):
        if not (self.width > 0 and self.height > 0 and self.display_size > 0
                and min(self.pixel_aspect) > 0):
            raise InputError(f"an image plane needs a positive size, display size and pixel aspect, got "
                             f"{self.width} x {self.height}, {self.display_size}, {tuple(self.pixel_aspect)}")

    def extent(self) -> np.ndarray:
        """The drawn (width, height) in the empty's units."""
        ax, ay = (float(a) for a in self.pixel_aspect)
        w, h = self.width * min(1.0, ax / ay), self.height * min(1.0, ay / ax)
        return np.array([w, h]) / max(w, h) * float(self.display_size)

    def to_pixels(self, plane_xy: np.ndarray) -> np.ndarray:
        """(n, 2) points in the empty's x, y -> (n, 2) pixels (y down from the top edge)."""
        extent = self.extent()
        fraction = (np.asarray(plane_xy, np.float64).reshape(-1, 2) - np.asarray(self.offset, np.float64) * extent) \
            / extent  # from the lower-left corner, y up
        return np.column_stack([fraction[:, 0] * self.width, (1.0 - fraction[:, 1]) * self.height])

    def to_plane(self, pixels: np.ndarray) -> np.ndarray:
        """(n, 2) pixels -> (n, 2) points in the empty's x, y: ``to_pixels``' inverse."""
        p = np.asarray(pixels, np.float64).reshape(-1, 2)
        extent = self.extent()
        fraction = np.column_stack([p[:, 0] / self.width, 1.0 - p[:, 1] / self.height])
        return (fraction + np.asarray(self.offset, np.float64)) * extent


def mean_face_landmarks(model, image_size: Tuple[int, int]) -> np.ndarray:
    """(68, 2) pixels: ``model``'s (a ``PhotoModel``) mean-face landmark vertices seen from the
    front (the fit's frontal rotation diag(1, -1, -1)), centred in the ``(width, height)`` photo and
    scaled to span MEAN_FACE_HEIGHT of its height or MEAN_FACE_WIDTH of its width."""
    width, height = image_size
    points = np.asarray(model.mean, np.float64)[model.landmarks68][:, :2] * [1.0, -1.0]
    low, high = points.min(0), points.max(0)
    scale = min(MEAN_FACE_WIDTH * width / (high[0] - low[0]), MEAN_FACE_HEIGHT * height / (high[1] - low[1]))
    return (points - (low + high) / 2) * scale + [width / 2, height / 2]


def write_image_landmarks(path: str | os.PathLike, points: np.ndarray) -> None:
    """Write (68, 2) pixel landmarks (NaN rows: missing) to ``path``, atomically: an iBUG ``.pts``
    (which has no missing points: InputError when some are) or a ``.json`` list of ``[x, y]`` /
    ``null``. Coordinates are written as Python's repr, which reads back exactly."""
    path = os.fspath(path)
    pts = np.asarray(points, np.float64)
    if pts.shape != (IBUG68_POINTS, 2):
        raise InputError(f"{path}: need the {IBUG68_POINTS} iBUG landmarks as x y pixels, got shape {pts.shape}", path)
    missing = np.isnan(pts).any(1)
    if np.isinf(pts).any():
        raise InputError(f"{path}: a landmark is infinite", path)
    lower = path.lower()
    if lower.endswith(".pts"):
        if missing.any():
            raise InputError(f"{path}: {int(missing.sum())} of {IBUG68_POINTS} landmarks are missing (first "
                             f"{int(np.flatnonzero(missing)[0])}) and a .pts file has no missing points: save as "
                             f".json, which keeps them as null", path)
        rows = "".join(f"{x!r} {y!r}\n" for x, y in pts.tolist())
        text = f"version: 1\nn_points: {IBUG68_POINTS}\n{{\n{rows}}}\n"
    elif lower.endswith(".json"):
        text = json.dumps([None if m else p for p, m in zip(pts.tolist(), missing, strict=True)]) + "\n"
    else:
        raise InputError(f"{path}: landmarks are saved as .pts (all {IBUG68_POINTS}) or .json (any)", path)
    with atomic_file(path) as fh:
        fh.write(text.encode("utf-8"))
