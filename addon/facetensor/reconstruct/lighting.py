"""Spherical-harmonic illumination of a baked face texture (the paper's illumination adjustment).

The numerics are the C++ core's (``_native.reconstruct``: ``fit_sh_lighting``,
``remove_shading``, ``apply_lighting``); this module chooses the samples
(skin only: eyes, brows, lips and nostrils masked around their iBUG-68
landmarks), works in linear light (the photo's sRGB values are decoded first
and the albedo encoded again) and reports the fit.

Coefficients are 9 x 3, real SH order (1; y, z, x; xy, yz, 3z^2 - 1, xz,
x^2 - y^2), in the face model's axes (ICT: x to the face's left, y up, z out
of the face), as shading per unit albedo: a texel's linear colour is
``albedo * (sh_basis(normal) @ coefficients)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _native
from ..colour_space import linear_to_srgb, srgb_to_linear
from ..errors import InputError

_rc = _native.reconstruct

# iBUG-68 groups that are not skin, and how far around their landmarks (cm on ICT's neutral
# face) the mask reaches: enough to cover the eye and lip interiors and the brows' hair.
MASKED_GROUPS = {
    "brows": (range(17, 27), 0.8),
    "nostrils": (range(31, 36), 0.7),
    "eyes": (range(36, 48), 1.1),
    "lips": (range(48, 68), 0.7),
}


def skin_vertex_mask(vertices: np.ndarray, landmarks68: np.ndarray, face_vertices: int) -> np.ndarray:
    """True for the skin vertices the lighting fit may use: the first ``face_vertices`` (the
    face area), less those near the brow, nostril, eye and lip landmarks."""
    vertices = np.asarray(vertices, dtype=np.float64)
    landmarks68 = np.asarray(landmarks68, dtype=np.int64)
    if landmarks68.shape != (68,):
        raise InputError(f"skin_vertex_mask needs the 68 landmark vertices, got {landmarks68.shape}")
    mask = np.zeros(len(vertices), dtype=bool)
    mask[:face_vertices] = True
    for group, radius in MASKED_GROUPS.values():
        points = vertices[landmarks68[list(group)]]
        near = np.zeros(len(vertices), dtype=bool)
        for p in points:  # a few dozen landmarks: one pass each
            near |= np.einsum("ij,ij->i", vertices - p, vertices - p) < radius * radius
        mask &= ~near
    return mask


@dataclass
class LightingFit:
    """What the fit found, for the report."""
    coefficients: np.ndarray  # 9 x 3, shading per unit (linear) albedo, model axes
    albedo: np.ndarray  # (3,) the one skin colour the fit started from (linear)
    r2: float
    r2_channel: np.ndarray
    r2_all: float
    n_samples: int
    n_used: int
    direction: np.ndarray  # (3,) unit, the first-order light direction (model axes)
    directional_ratio: float

    def report(self) -> dict:
        return {
            "model": "second-order spherical harmonics, 9 coefficients per channel, linear RGB, model axes",
            "coefficients": np.round(self.coefficients, 6).tolist(),
            "skin_albedo_linear": np.round(self.albedo, 6).tolist(),
            "r2": round(float(self.r2), 6),
            "r2_channel": np.round(self.r2_channel, 6).tolist(),
            "r2_all_samples": round(float(self.r2_all), 6),
            "samples": int(self.n_samples),
            "samples_kept": int(self.n_used),
            "direction": np.round(self.direction, 6).tolist(),
            "directional_ratio": round(float(self.directional_ratio), 6),
        }


def fit_lighting(colours: np.ndarray, normals: np.ndarray, *, trim: float = 2.5,
                 linear: bool = False) -> LightingFit:
    """SH lighting from skin samples: colours k x 3 in [0, 1] (sRGB unless ``linear``), unit
    normals k x 3."""
    colours = np.asarray(colours, dtype=np.float32)
    if not linear:
        colours = srgb_to_linear(colours)
    options = _rc.ShLightingOptions()
    options.trim = trim
    fit = _rc.fit_sh_lighting(colours, np.asarray(normals, dtype=np.float32), options)
    return LightingFit(np.array(fit.coefficients), np.array(fit.albedo), fit.r2, np.array(fit.r2_channel),
                       fit.r2_all, fit.n_samples, fit.n_used, np.array(fit.direction), fit.directional_ratio)


def remove_lighting(colours: np.ndarray, normals: np.ndarray, coefficients: np.ndarray,
                    floor: float = 0.2) -> np.ndarray:
    """The albedo (sRGB, k x 3) of sRGB colours lit by ``coefficients``."""
    linear = srgb_to_linear(np.asarray(colours, np.float32))
    return linear_to_srgb(_rc.remove_shading(linear, np.asarray(normals, np.float32),
                                             np.asarray(coefficients, np.float64), floor))


def relight(albedo: np.ndarray, normals: np.ndarray, coefficients: np.ndarray | None = None) -> np.ndarray:
    """sRGB albedo (k x 3) lit by SH ``coefficients`` (9 x 3), or by neutral light when None."""
    if coefficients is None:
        coefficients = _rc.neutral_lighting()
    lit = _rc.apply_lighting(srgb_to_linear(np.asarray(albedo, np.float32)), np.asarray(normals, np.float32),
                             np.asarray(coefficients, np.float64))
    return linear_to_srgb(np.asarray(lit, np.float32))


def direction_error_degrees(a: np.ndarray, b: np.ndarray) -> float:
    """The angle in degrees between two directions (any lengths)."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))
