"""Landmarks placed by hand on the photo (issue 12's primary path, as in the paper): the bpy-free
half of Blender's photo markers (``blender/photo_marks.py``).

- ``marker_name`` / ``landmark_group``: markers are named by iBUG index and group (``30_nose``);
- ``ImagePlane``: where a photo lies in the frame of the Blender image empty that shows it, and
  the exact map between that plane and the fit's pixels (x right, y down, the image's top-left
  corner at (0, 0), its bottom-right at (width, height));
- ``mean_face_landmarks``: the model's mean face seen from the front and placed in the middle of
  the photo, the markers' start when no detector is at hand, so that they only need nudging.

Saving them is ``io.landmarks.write_image_landmarks``, beside the readers.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..io.landmarks import IBUG68_GROUPS

# iBUG index -> its group's name (jaw, left_eyebrow, ...: the image's left, as menpo names them)
LANDMARK_GROUPS = tuple(name for name, size, _ in IBUG68_GROUPS for _ in range(size))
MEAN_FACE_HEIGHT = 0.5  # the mean face's landmarks span this fraction of the photo's height ...
MEAN_FACE_WIDTH = 0.6   # ... or of its width, whichever is smaller


def landmark_group(index: int) -> str:
    """The iBUG group ("jaw", "nose", ...) of landmark ``index`` (0-67)."""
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
    offset: tuple[float, float] = (-0.5, -0.5)
    pixel_aspect: tuple[float, float] = (1.0, 1.0)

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


def mean_face_landmarks(model, image_size: tuple[int, int]) -> np.ndarray:
    """(68, 2) pixels: ``model``'s (a ``PhotoModel``) mean-face landmark vertices seen from the
    front (the fit's frontal rotation diag(1, -1, -1)), centred in the ``(width, height)`` photo and
    scaled to span MEAN_FACE_HEIGHT of its height or MEAN_FACE_WIDTH of its width."""
    width, height = image_size
    points = np.asarray(model.mean, np.float64)[model.landmarks68][:, :2] * [1.0, -1.0]
    low, high = points.min(0), points.max(0)
    scale = min(MEAN_FACE_WIDTH * width / (high[0] - low[0]), MEAN_FACE_HEIGHT * height / (high[1] - low[1]))
    return (points - (low + high) / 2) * scale + [width / 2, height / 2]
