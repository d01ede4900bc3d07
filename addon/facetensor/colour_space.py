"""sRGB encoding (IEC 61966-2-1) and scene-linear light: the one home of the conversion.

Images, scan files and vertex colours store sRGB-encoded values in [0, 1] (bytes / 255); Blender's
float colour attributes and the lighting fit work in linear light. The clipping rule, the same both
ways: values are clipped to [0, 1] before they are converted, since an encoded or displayable colour
has no meaning outside it (a relit texel brighter than white is white, a negative one black).
The dtype is kept: float32 in, float32 out (the photo texture's buffers); any other input (float64,
integers, lists) is computed and returned as float64. bpy-free, numpy only.
"""
from __future__ import annotations

import numpy as np

# Where the curve switches from the linear toe to the power law, on each side of the conversion.
SRGB_TOE = 0.04045
LINEAR_TOE = 0.0031308


def _clipped(c) -> np.ndarray:
    a = np.asarray(c)
    return np.clip(a if a.dtype == np.float32 else a.astype(np.float64), 0.0, 1.0)


def srgb_to_linear(c) -> np.ndarray:
    """sRGB-encoded values (clipped to [0, 1]) to scene-linear light, as Blender stores a float
    colour attribute; float32 stays float32, anything else becomes float64."""
    c = _clipped(c)
    return np.where(c <= SRGB_TOE, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(c.dtype, copy=False)


def linear_to_srgb(c) -> np.ndarray:
    """The inverse of ``srgb_to_linear``: linear light (clipped to [0, 1]) sRGB-encoded, as it is
    written to an image or a file's colours; float32 stays float32, anything else becomes float64."""
    c = _clipped(c)
    return np.where(c <= LINEAR_TOE, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055).astype(c.dtype, copy=False)
