"""Left-right mirror images on a symmetric template (the ICT topology).

The ICT neutral is left-right symmetric about x = 0 in its own frame (x to
the subject's left, y up, z forward). ``mirror_map(vertices)`` pairs each
vertex with the vertex nearest to its mirror image (-x, y, z), once; a
displacement field d mirrors to ``mirror_field(d, map)``: the partner's
displacement with its x component negated. ``mirror_asymmetry(d, map)`` is
the mean over vertices of |d - mirror(d)| in the field's units: 0 for a
symmetric expression, twice the mean displacement |d| for one that moves one
side only or an antisymmetric one (d = -mirror(d)), and the mean displacement
itself when half of the motion is one-sided.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

FLIP_X = np.array([-1.0, 1.0, 1.0])


@dataclass(frozen=True)
class MirrorMap:
    """partner : (n,) the vertex nearest to each vertex's mirror image;
    gap : (n,) that distance, in the vertices' units (how symmetric the template is there)."""
    partner: np.ndarray
    gap: np.ndarray

    @property
    def n_vertices(self) -> int:
        return int(self.partner.shape[0])


def mirror_map(vertices: np.ndarray) -> MirrorMap:
    """Each vertex's mirror partner on a template symmetric about x = 0 (n, 3)."""
    from .. import _native
    V = np.asarray(vertices, np.float64)
    if V.ndim != 2 or V.shape[1] != 3 or len(V) == 0:
        raise InputError(f"mirror_map needs (n, 3) vertices, got shape {V.shape}")
    # A kd-tree over the vertices: the native surface's nearest-vertex query needs triangles;
    # a point cloud's degenerate triangles (i, i, i) carry none of the geometry that matters.
    tri = np.repeat(np.arange(len(V), dtype=np.int32)[:, None], 3, axis=1)
    hits = _native.register.Surface(V, tri).closest_points(V * FLIP_X, k=1)
    partner = np.asarray(hits.nearest_vertices, np.int64)
    gap = np.linalg.norm(V[partner] - V * FLIP_X, axis=1)
    return MirrorMap(partner, gap)


def ict_mirror_map(ict=None, n_vertices: int | None = None) -> MirrorMap:
    """The ICT neutral's mirror map (its first ``n_vertices``, default the face area)."""
    from . import ict as ictmod
    model = ictmod.load_ict() if ict is None else ict
    n = ictmod.FACE_AREA if n_vertices is None else int(n_vertices)
    return mirror_map(model.neutral.vertices[:n])


def mirror_field(displacement: np.ndarray, mirror: MirrorMap) -> np.ndarray:
    """The mirror image of a displacement field (..., n, 3)."""
    d = np.asarray(displacement, np.float64)
    if d.shape[-2:] != (mirror.n_vertices, 3):
        raise InputError(f"displacement of shape {d.shape} does not fit a mirror map of "
                         f"{mirror.n_vertices} vertices")
    return d[..., mirror.partner, :] * FLIP_X


def mirror_asymmetry(displacement: np.ndarray, mirror: MirrorMap) -> np.ndarray:
    """Mean over vertices of |d - mirror(d)| (in d's units), for each leading index of d (..., n, 3)."""
    d = np.asarray(displacement, np.float64)
    return np.linalg.norm(d - mirror_field(d, mirror), axis=-1).mean(axis=-1)


def with_mirror_images(faces: np.ndarray, subjects, mirror: MirrorMap, *labels, suffix: str = "~mirror"):
    """The faces (N, n, 3) followed by their mirror images, each mirrored subject a new
    subject (its id + ``suffix``), and each of ``labels`` (N,) repeated for them.

    A discriminant direction divides by the within-class spread. A left-right
    asymmetry varies little within a class, so a sample whose subjects lean to one
    side on average gets a one-sided direction (a smirk), however small the lean.
    Fitting on the faces and their mirror images makes every direction exactly
    symmetric on a symmetric template, and keeps the spread of asymmetry."""
    V = np.asarray(faces)
    if V.ndim != 3 or V.shape[1:] != (mirror.n_vertices, 3):
        raise InputError(f"faces of shape {V.shape} do not fit a mirror map of {mirror.n_vertices} vertices")
    flipped = (V[:, mirror.partner, :] * FLIP_X).astype(V.dtype)
    s = np.asarray(subjects).astype(str)
    out = [np.concatenate([V, flipped]), np.concatenate([s, np.char.add(s, suffix)])]
    out += [np.concatenate([np.asarray(l), np.asarray(l)]) for l in labels]
    return tuple(out)
