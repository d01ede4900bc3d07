"""Length units, and the one summary of errors in millimetres.

Faces on the ICT topology are in centimetres; scans come in mm, cm or m;
every error the project reports is in mm. bpy-free, numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError

UNITS = ("mm", "cm", "m")
MM_PER = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
CM_PER = {"mm": 0.1, "cm": 1.0, "m": 100.0}


def check_units(units: str, what: str = "units") -> str:
    """``units`` if it is one of ``UNITS``; ValueError naming ``what`` otherwise."""
    if units not in UNITS:
        raise InputError(f"{what}={units!r}: use one of {', '.join(UNITS)}")
    return units


def to_mm(values, units: str) -> np.ndarray:
    """``values`` (lengths in ``units``) in millimetres, as float64."""
    return np.asarray(values, np.float64) * MM_PER[check_units(units)]


def mm_summary(errors_mm) -> dict[str, float]:
    """Mean, median, 95th percentile, max and count of errors in mm (``{"n": 0}`` when empty)."""
    e = np.asarray(errors_mm, np.float64)
    if e.size == 0:
        return {"n": 0}
    return {"mean": float(e.mean()), "median": float(np.median(e)), "p95": float(np.percentile(e, 95)),
            "max": float(e.max()), "n": int(e.size)}


@dataclass(frozen=True)
class ErrorStats:
    """Mean and 95th percentile of per-vertex errors (mm) over faces x vertices."""
    mean_mm: float
    p95_mm: float
    n_faces: int
    n_vertices: int

    @classmethod
    def of(cls, errors_mm) -> ErrorStats:
        """From per-vertex errors in mm, (faces, vertices) or (vertices,) for one face."""
        e = np.atleast_2d(np.asarray(errors_mm, np.float64))
        return cls(float(e.mean()), float(np.percentile(e, 95)), e.shape[0], e.shape[1])

    def __str__(self) -> str:
        return (f"mean {self.mean_mm:.2f} mm, 95th percentile {self.p95_mm:.2f} mm "
                f"over {self.n_faces} faces x {self.n_vertices} vertices")
