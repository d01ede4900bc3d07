"""The active shape model (Cootes et al. 1995): PCA of faces in correspondence,
synthesis with each mode's coefficient kept within ±3 sqrt(lambda).

``fit_pca`` is the PCA itself, for sharing one between fits of the same faces
(``fit_discriminant(..., pca=)``, ``fit_tensor(..., pca=)``): at BU-3DFE size
the N x N Gram matrix and its eigenvectors are most of a fit's time."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .. import _native
from ..errors import InputError
from . import model_file
from .inputs import faces_array, sample_matrix
from .limits import LIMIT_SD

KIND = "asm"


@dataclass(frozen=True)
class PCA:
    """PCA of N faces (N x 3n, rows in order), to give to several fits of those same faces.

    ``native`` is the core's PCA (what the native fits take back); its arrays, read-only views:
    mean (3n,) float64; variances (m,) descending; scores (N, m) float64; components (k, 3n)
    float32, the leading modes holding component_energy (float64 and all m modes on the
    covariance route, N > 3n); sample_weights (N, m) on the Gram route (N <= 3n): mode j is
    Xc^T sample_weights[:, j]."""
    native: _native.model.PCA
    component_energy: float
    shape: tuple                # (N, n, 3) of the faces it was fitted to

    mean = property(lambda self: self.native.mean)
    variances = property(lambda self: self.native.variances)
    scores = property(lambda self: self.native.scores)
    components = property(lambda self: self.native.components)
    sample_weights = property(lambda self: self.native.sample_weights)
    total_variance = property(lambda self: float(self.native.total_variance))

    def require_fits(self, faces: np.ndarray, what: str) -> None:
        if tuple(np.shape(faces)) != self.shape:
            raise InputError(f"{what}: the given PCA is of faces of shape {self.shape}, not of these "
                             f"{tuple(np.shape(faces))}; it must be the PCA of exactly these faces, in order")


def fit_pca(faces: np.ndarray, component_energy: float = 1.0) -> PCA:
    """PCA of (N, n, 3) faces, forming components for the leading modes holding
    ``component_energy`` of the variance (0: none). Give ``component_energy=points_energy``
    to share it with ``fit_tensor``."""
    faces = faces_array(faces)
    if not 0 <= component_energy <= 1:
        raise InputError(f"component_energy must be in [0, 1], got {component_energy}")
    gram = faces.shape[0] <= 3 * faces.shape[1]
    return PCA(native=_pca(sample_matrix(faces), -1, component_energy, float_components=gram),
               component_energy=float(component_energy), shape=tuple(faces.shape))


def _pca(X: np.ndarray, max_modes: int, component_energy: float, float_components: bool) -> _native.model.PCA:
    o = _native.model.PCAOptions()
    o.max_modes = int(max_modes)
    o.component_energy = float(component_energy)
    o.float_components = bool(float_components)
    return _native.model.pca(X, o)


@dataclass(frozen=True)
class ShapeModel:
    """The active shape model: the mean face and its PCA modes with their variances."""
    kind: ClassVar[str] = KIND  # the model file's kind (model/__init__.py: load_model)
    mean: np.ndarray        # (n, 3) float32
    modes: np.ndarray       # (k, n, 3) float32, orthonormal as 3n vectors, by decreasing variance
    variances: np.ndarray   # (k,) eigenvalues lambda_i
    total_variance: float   # of all modes, so explained ratios are honest
    units: str = "cm"
    source: str = ""

    @property
    def vertex_count(self) -> int:
        return int(self.mean.shape[0])

    @property
    def explained(self) -> np.ndarray:
        """Fraction of the total variance each kept mode explains."""
        return self.variances / self.total_variance if self.total_variance > 0 else self.variances * 0

    @property
    def limits(self) -> np.ndarray:
        """±3 sqrt(lambda_i): the largest coefficient synthesis allows per mode."""
        return LIMIT_SD * np.sqrt(self.variances)

    def synthesise(self, b) -> np.ndarray:
        """mean + sum_i b_i mode_i, each b_i clipped to ±3 sqrt(lambda_i). b: up to k coefficients."""
        b = np.asarray(b, np.float64).ravel()
        if b.size > self.modes.shape[0]:
            raise InputError(f"{b.size} coefficients for a model of {self.modes.shape[0]} modes")
        if not np.isfinite(b).all():
            raise InputError("shape coefficients must be finite")
        b = np.clip(b, -self.limits[:b.size], self.limits[:b.size])
        return self.mean + np.tensordot(b, self.modes[:b.size], axes=1)

    def mode_walk(self, mode: int, sds=(-LIMIT_SD, -LIMIT_SD / 2, 0, LIMIT_SD / 2, LIMIT_SD)) -> np.ndarray:
        """(len(sds), n, 3): the mean moved along one mode by the given multiples of sqrt(lambda)."""
        if not 0 <= mode < self.modes.shape[0]:
            raise InputError(f"mode {mode} is outside the model's {self.modes.shape[0]} modes")
        return np.stack([self.synthesise(np.eye(mode + 1)[mode] * s * np.sqrt(self.variances[mode]))
                         for s in sds])

    def coefficients(self, face: np.ndarray) -> np.ndarray:
        """Least-squares coefficients of a face (n, 3) in the model (unclipped)."""
        face = np.asarray(face, np.float64)
        if face.shape != self.mean.shape:
            raise InputError(f"face has shape {face.shape}, the model needs {self.mean.shape}")
        return self.modes.reshape(self.modes.shape[0], -1) @ (face - self.mean).ravel()

    def save(self, path) -> None:
        model_file.save(path, KIND, {"mean": self.mean, "modes": self.modes, "variances": self.variances,
                                     "total_variance": np.array(self.total_variance),
                                     "units": np.array(self.units), "source": np.array(self.source)})

    @classmethod
    def load(cls, path) -> ShapeModel:
        f = model_file.load(path, KIND)
        modes = f.array("modes", np.float32, ndim=3)
        k, n = modes.shape[:2]
        return cls(mean=f.array("mean", np.float32, shape=(n, 3)), modes=f.array("modes", np.float32, shape=(k, n, 3)),
                   variances=f.array("variances", np.float64, shape=(k,)),
                   total_variance=float(f.array("total_variance", np.float64, shape=())),
                   units=str(f.array("units", str, shape=())), source=str(f.array("source", str, shape=())))


def fit_asm(faces: np.ndarray, energy: float = 0.98, max_modes: int = -1, units: str = "cm",
            source: str = "") -> ShapeModel:
    """PCA of (N, n, 3) faces keeping the leading modes that explain ``energy`` of the variance."""
    faces = faces_array(faces)
    if faces.shape[0] < 2:
        raise InputError(f"a shape model needs at least 2 faces, got {faces.shape[0]}")
    if not 0 < energy <= 1:
        raise InputError(f"energy must be in (0, 1], got {energy}")
    r = _pca(sample_matrix(faces), max_modes, energy, float_components=True)
    k = r.components.shape[0]
    n = faces.shape[1]
    return ShapeModel(mean=r.mean.reshape(n, 3).astype(np.float32),
                      modes=r.components.reshape(k, n, 3),
                      variances=r.variances[:k].copy(), total_variance=float(r.total_variance),
                      units=units, source=source)
