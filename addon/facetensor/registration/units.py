"""Length units of a scan: given, or guessed from its size.

A face is about 14 cm wide whatever the scanner wrote, so the unit is the one
of mm, cm and m that brings a size measured on the scan closest to that of a
real face: the outer eye corners (iBUG 36 and 45, about 9.5 cm apart) when
iBUG landmarks with both corners are given (a partial set or the 51 inner
points too), else the RMS distance of the vertices from their centroid
(5-10 cm for a face scan, more for a head).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ..io.landmarks import IBUG68_POINTS
from ..units import CM_PER

_EYE_CORNERS_CM = 9.5  # iBUG 36-45, adult faces (anthropometric tables: 8.5-10.5 cm)
_RMS_RADIUS_CM = 8.0   # face scans: 5-10 cm; whole heads about 10-12


class Units(NamedTuple):
    """A scan's units, cm per unit, and whether (and why) they were detected rather than given."""
    name: str        # "mm", "cm" or "m"
    cm_per_unit: float
    detected: bool   # False when given
    reason: str      # what the guess rests on (or "given")


def units_of(points: np.ndarray, given: str | None = None, landmarks: np.ndarray | None = None,
             source: str = "the scan") -> Units:
    """The scan's units: ``given`` ("mm", "cm", "m") or detected (see the module note)."""
    if given is not None:
        if given not in CM_PER:
            raise InputError(f"{source}: unknown units {given!r} (use one of mm, cm, m)", path=source or None)
        return Units(given, CM_PER[given], False, "given")
    corners = None if landmarks is None or len(landmarks) < IBUG68_POINTS else np.asarray(landmarks)[[36, 45], :3]
    if corners is not None and np.isfinite(corners).all():
        size = float(np.linalg.norm(corners[0] - corners[1]))
        expected, what = _EYE_CORNERS_CM, "outer eye corners (landmarks 36-45)"
    else:
        centred = points - points.mean(0)
        size = float(np.sqrt((centred ** 2).sum(1).mean()))
        expected, what = _RMS_RADIUS_CM, "RMS radius of the vertices"
    if not size > 0 or not math.isfinite(size):
        raise InputError(f"{source}: cannot detect units, the {what} is {size}", path=source or None)
    name = min(CM_PER, key=lambda u: abs(math.log(size * CM_PER[u] / expected)))
    ratio = size * CM_PER[name] / expected
    if not 0.3 < ratio < 3:
        raise InputError(f"{source}: cannot detect units: the {what} is {size:.4g}, "
                         f"{size * CM_PER[name]:.3g} cm in the nearest unit ({name}), far from a face's "
                         f"{expected} cm; give the units explicitly", path=source or None)
    return Units(name, CM_PER[name], True, f"{what} {size:.4g} {name} = {size * CM_PER[name]:.3g} cm")
