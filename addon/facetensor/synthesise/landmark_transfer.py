"""Landmark-based expression transfer (the paper's section 4) and its dense variant.

1. From a source subject's neutral and expression faces, take the displacement
   of each landmark.
2. Move the displacements to the target: the similarity (rotation + scale)
   that best maps the source's neutral landmarks onto the target's is applied
   to them, so a smaller or turned face gets displacements to match.
3. Interpolate them over the whole target with a 3D thin-plate spline
   (prepared once per target and landmark set: afterwards each new source or
   intensity costs one small matrix product in the native core).
4. Apply at intensity t: target + t * field. t > 1 exaggerates (the paper's
   caricature, figure 5).

The dense variant needs source and target in correspondence and moves every
vertex's displacement, after the same similarity computed on all vertices.
"""
from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from .. import _native
from ..data.landmark_sets import LANDMARK_SETS, RIM_ANCHORS, landmark_indices
from ..errors import InputError
from ..io.landmarks import read_landmarks

ALIGNMENTS = ("similarity", "rigid", "local", "none")
LOCAL_NEIGHBOURS = 6  # landmarks that shape each landmark's local frame


def _points(name: str, a, n_cols: int = 3) -> np.ndarray:
    a = np.asarray(a, np.float64)
    if a.ndim != 2 or a.shape[1] != n_cols:
        raise InputError(f"{name} must be an (n, {n_cols}) array, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise InputError(f"{name} has NaN or infinite coordinates")
    return np.ascontiguousarray(a)


def _alignment(src: np.ndarray, dst: np.ndarray, align: str) -> np.ndarray:
    """The linear map (3 x 3, or (L, 3, 3) per landmark for "local") taking source
    displacement vectors into the target's frame."""
    if align not in ALIGNMENTS:
        raise InputError(f"alignment must be one of {ALIGNMENTS}, got {align!r}")
    if align == "none":
        return np.eye(3)
    pose = _native.register.procrustes(src, dst, align != "rigid").transform
    A = pose.s * pose.R
    return _local_frames(src, dst, A) if align == "local" else A


def _local_frames(src: np.ndarray, dst: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Per-landmark maps: each landmark's frame (the principal axes of its nearest
    landmarks) on the source turned onto its frame on the target, scaled like A.
    Where the two faces bend differently (a rounder cheek, a flatter brow) a
    displacement follows the local surface instead of the global rotation."""
    L = len(src)
    k = min(LOCAL_NEIGHBOURS, L - 1)
    scale = np.cbrt(abs(np.linalg.det(A)))
    out = np.empty((L, 3, 3))
    for i in range(L):
        nb = np.argsort(np.linalg.norm(src - src[i], axis=1))[: k + 1]
        F = []
        for pts in (src[nb], dst[nb]):
            _, _, Vt = np.linalg.svd(pts - pts.mean(0))
            F.append(Vt)  # rows: principal axes, the last the local normal
        Fs, Ft = F
        # axes have no sign of their own: orient the target's like the globally mapped source's
        Ft *= np.sign(np.sum(Ft * (Fs @ A.T / scale), axis=1))[:, None]
        R = Ft.T @ Fs
        if np.linalg.det(R) < 0:
            R = Ft.T @ np.diag([1, 1, -1]) @ Fs
        out[i] = scale * R
    return out


class LandmarkTransfer:
    """Expression transfer onto one target face through a set of landmarks.

    target: (n, 3) neutral vertices; landmarks: a set name ("33", "43"), a
    landmark file (facetensor.io.landmarks), vertex indices, or (L, 3) points
    on or near the target surface (each within
    ``max_distance`` of a vertex, in the target's units). ``anchors``: vertex
    indices held still (zero displacement), "rim" for the ICT topology's
    ``RIM_ANCHORS``, or None for the paper's landmarks-only interpolation.
    """

    def __init__(self, target: np.ndarray, landmarks="43", anchors=None, regularisation: float = 0.0,
                 max_distance: float = 0.5):
        self.target = _points("the target face", target)
        n = self.target.shape[0]
        if isinstance(landmarks, (str, os.PathLike)):
            name = os.fspath(landmarks)
            landmarks = landmark_indices(name) if name in LANDMARK_SETS else read_landmarks(name)
        lm = np.asarray(landmarks)
        if lm.ndim == 1:
            if lm.dtype.kind not in "iu":
                raise InputError(f"landmark indices must be integers, got {lm.dtype}")
            outside = np.flatnonzero((lm < 0) | (lm >= n))
            if outside.size:
                raise InputError(f"landmark {outside[0]} is vertex {lm[outside[0]]}, outside the mesh "
                                 f"of {n} vertices")
            uniq, counts = np.unique(lm, return_counts=True)
            if (counts > 1).any():
                raise InputError(f"vertex {uniq[counts > 1][0]} is used by more than one landmark")
            self.indices = lm.astype(np.int64)
            points = self.target[self.indices]
        else:
            points = _points("the landmark points", lm)
            d = np.sqrt(((points[:, None, :] - self.target[None, :, :]) ** 2).sum(-1))
            nearest = d.argmin(1)
            far = np.flatnonzero(d[np.arange(len(points)), nearest] > max_distance)
            if far.size:
                i = far[0]
                raise InputError(f"landmark {i} is {d[i, nearest[i]]:.3g} from the nearest vertex of the "
                                 f"target (more than {max_distance}): it is outside the mesh")
            self.indices = nearest
        self.landmarks = points
        anchors = np.asarray(RIM_ANCHORS if isinstance(anchors, str) and anchors == "rim" else
                             ([] if anchors is None else anchors), np.int64)
        if anchors.size and (anchors.min() < 0 or anchors.max() >= n):
            raise InputError(f"anchor vertex {anchors.max()} is outside the mesh of {n} vertices")
        if np.intersect1d(anchors, self.indices).size:
            raise InputError("a vertex cannot be both a landmark and an anchor")
        self.anchors = anchors
        controls = np.vstack([points, self.target[anchors]])
        self._tps = _native.synthesise.ThinPlateSpline(controls, self.target, float(regularisation))

    @property
    def n_landmarks(self) -> int:
        return int(self.landmarks.shape[0])

    def landmark_displacements(self, source_neutral: np.ndarray, source_expression: np.ndarray,
                               align: str = "similarity") -> np.ndarray:
        """(L, 3) source landmark displacements, mapped into the target's frame."""
        sn = _points("the source neutral landmarks", source_neutral)
        se = _points("the source expression landmarks", source_expression)
        if sn.shape != (self.n_landmarks, 3) or se.shape != sn.shape:
            raise InputError(f"the source landmarks have shapes {sn.shape} and {se.shape}; this transfer "
                             f"has {self.n_landmarks} landmarks")
        A = _alignment(sn, self.landmarks, align)
        d = se - sn
        return np.einsum("lij,lj->li", A, d) if A.ndim == 3 else d @ A.T

    def field(self, source_neutral: np.ndarray, source_expression: np.ndarray,
              align: str = "similarity") -> np.ndarray:
        """(n, 3) float32 dense displacement of the target at intensity 1.

        The source arguments are landmark positions (L, 3), or whole faces
        (n_src, 3) in the topology the landmark indices refer to.
        """
        sn, se = np.asarray(source_neutral), np.asarray(source_expression)
        if sn.ndim == 2 and sn.shape[0] != self.n_landmarks:
            sn, se = sn[self.indices], se[self.indices]
        d = self.landmark_displacements(sn, se, align)
        return self._tps.apply(np.vstack([d, np.zeros((self.anchors.size, 3))]), 1.0)

    def synthesise(self, field: np.ndarray, t: float = 1.0) -> np.ndarray:
        """target + t * field: t in [0, 1] interpolates, t > 1 exaggerates."""
        return (self.target + float(t) * np.asarray(field, np.float64)).astype(np.float32)


def dense_transfer_field(source_neutral: np.ndarray, source_expression: np.ndarray, target: np.ndarray,
                         align: str = "similarity", align_vertices: Sequence[int] | None = None) -> np.ndarray:
    """(n, 3) displacement of every vertex, moved from a source onto a target in correspondence."""
    sn = _points("the source neutral", source_neutral)
    se = _points("the source expression", source_expression)
    tg = _points("the target", target)
    if not (sn.shape == se.shape == tg.shape):
        raise InputError(f"dense transfer needs faces in correspondence; got shapes {sn.shape}, {se.shape} "
                         f"and {tg.shape}")
    idx = slice(None) if align_vertices is None else np.asarray(align_vertices)
    if align == "local":
        raise InputError("dense transfer aligns the whole face: use 'similarity', 'rigid' or 'none'")
    A = _alignment(sn[idx], tg[idx], align)
    return ((se - sn) @ A.T).astype(np.float32)


class DeformationTransfer:
    """Deformation transfer (Sumner & Popovic 2004) onto one target, prepared once.

    Source and target must be in correspondence (the same topology, given by
    ``triangles``). Each source triangle's change of shape is imposed on the
    target's triangle, so the target's own proportions shape the result; the
    free translation is set so the mean displacement matches the similarity-
    aligned source's, as the dense transfer's does.
    """

    def __init__(self, target: np.ndarray, triangles: np.ndarray):
        self.target = _points("the target face", target)
        tri = np.asarray(triangles)
        if tri.ndim != 2 or tri.shape[1] != 3:
            raise InputError(f"triangles must be an (m, 3) array, got shape {tri.shape}")
        self._dt = _native.synthesise.DeformationTransfer(self.target, np.ascontiguousarray(tri, np.int32))

    def field(self, source_neutral: np.ndarray, source_expression: np.ndarray,
              align: str = "similarity") -> np.ndarray:
        """(n, 3) float32 displacement of the target at intensity 1."""
        sn = _points("the source neutral", source_neutral)
        se = _points("the source expression", source_expression)
        d = self._dt.apply(sn, se)
        mean = dense_transfer_field(sn, se, self.target, align).mean(0)
        return (d - d.mean(0) + mean).astype(np.float32)
