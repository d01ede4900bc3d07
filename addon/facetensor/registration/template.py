"""The template registered onto every scan: a mesh, its landmark vertices and,
optionally, a linear morphable model (mean = the template, plus shapes with prior
standard deviations) that guides the fit before the non-rigid ICP."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..io.mesh import Mesh


@dataclass(frozen=True)
class RegistrationTemplate:
    """mesh : the template (its units are ``units``); landmarks : name -> (L,) vertex
    indices (``"ibug68"``: the 68 iBUG / Multi-PIE points, in their order; the ICT
    template also has ``"set33"`` and ``"set43"``, the paper's sets);
    nose_tip : a vertex (crop centre); basis : (k, 3n) float32 shape displacements
    or None; sd : (k,) their prior standard deviations; n_identity : how many of the first
    shapes are identity (the person), the rest being expression (``register_subject`` holds the
    identity over a person's scans)."""
    mesh: Mesh
    landmarks: dict[str, np.ndarray] = field(default_factory=dict)
    nose_tip: int = 0
    basis: np.ndarray | None = None
    sd: np.ndarray | None = None
    units: str = "cm"
    name: str = "template"
    n_identity: int = 0

    def __post_init__(self):
        n = self.mesh.n_vertices
        if n == 0 or self.mesh.n_faces == 0:
            raise InputError(f"{self.name}: the template mesh is empty")
        for key, idx in self.landmarks.items():
            idx = np.asarray(idx)
            if idx.ndim != 1 or (idx.size and (idx.min() < 0 or idx.max() >= n)):
                raise InputError(f"{self.name}: landmark set {key!r} has indices outside 0..{n - 1}")
        if not 0 <= self.nose_tip < n:
            raise InputError(f"{self.name}: nose_tip {self.nose_tip} outside 0..{n - 1}")
        if (self.basis is None) != (self.sd is None):
            raise InputError(f"{self.name}: give both basis and sd, or neither")
        if self.basis is not None:
            if self.basis.ndim != 2 or self.basis.shape[1] != 3 * n or self.basis.dtype != np.float32:
                raise InputError(f"{self.name}: basis must be float32 (k, {3 * n}), got "
                                 f"{self.basis.dtype} {self.basis.shape}")
            if self.sd.shape != (self.basis.shape[0],) or not (self.sd > 0).all():
                raise InputError(f"{self.name}: sd must be ({self.basis.shape[0]},) and > 0")
        k = 0 if self.basis is None else self.basis.shape[0]
        if not 0 <= self.n_identity <= k:
            raise InputError(f"{self.name}: n_identity={self.n_identity} outside 0..{k} (the shapes)")

    @property
    def n_vertices(self) -> int:
        return self.mesh.n_vertices

    def triangles(self) -> np.ndarray:
        return self.mesh.triangles()


def ict_template(model=None, n_vertices: int | None = None, n_identity: int | None = None,
                 n_expression: int | None = None, expression_sd: float = 0.5) -> RegistrationTemplate:
    """The ICT face area (9,409 vertices by default) with its 68 landmarks and, as the
    morphable model, its identity shapes (sd 1: they are one-sd PCA modes) and expression
    blendshapes (sd ``expression_sd``: weights live in [0, 1]). ``model``: an
    ICTModel (default: ``load_ict()``); ``n_identity``/``n_expression``: how many
    of each (default all; 0 for none)."""
    from ..data import ict as ictmod
    model = ictmod.load_ict() if model is None else model
    n = ictmod.FACE_AREA if n_vertices is None else int(n_vertices)
    ni = model.n_identity if n_identity is None else int(n_identity)
    ne = model.n_expression if n_expression is None else int(n_expression)
    mesh = model.neutral.crop_prefix(n)
    parts = [model.identity_deltas[:ni, :n].reshape(ni, 3 * n), model.expression_deltas[:ne, :n].reshape(ne, 3 * n)]
    basis = np.ascontiguousarray(np.concatenate(parts), np.float32) if ni + ne else None
    sd = np.r_[np.ones(ni), np.full(ne, float(expression_sd))] if ni + ne else None
    from ..data.landmark_sets import LANDMARK_SETS, NOSE_TIP, landmark_indices
    lm = np.asarray(model.landmarks68, np.int64)
    landmarks = {"ibug68": lm} if lm.size == 68 and lm.max() < n else {}
    for name in LANDMARK_SETS:  # the paper's 33 and 43 (docs/landmarks.md), face-area vertices
        idx = np.asarray(landmark_indices(name), np.int64)
        if idx.max() < n:
            landmarks[f"set{name}"] = idx
    return RegistrationTemplate(mesh, landmarks, NOSE_TIP if NOSE_TIP < n else 0, basis, sd, "cm",
                                f"ICT face ({n} vertices, {ni} identity + {ne} expression shapes)",
                                n_identity=ni if ni + ne else 0)
