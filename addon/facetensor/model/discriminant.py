"""Multi-class PCA + mLDA (Thomaz, Kitani & Gillies 2006): at most g - 1
discriminant directions between g classes of faces, in vertex space."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import _native
from ..errors import InputError
from .asm import PCA
from .inputs import faces_array, labels_array, sample_matrix


@dataclass(frozen=True)
class DiscriminantModel:
    """Multi-class PCA + mLDA: the mean face, the discriminant directions and each class's spread along them."""
    classes: tuple
    mean: np.ndarray         # (n, 3)
    directions: np.ndarray   # (k, n, 3), unit as 3n vectors, most discriminant first
    eigenvalues: np.ndarray  # (k,) of S_p*^-1 S_b
    class_means: np.ndarray  # (g, k) each class's mean coordinate along each direction
    class_sds: np.ndarray    # (g, k)
    n_modes: int
    n_raised: int

    def project(self, faces: np.ndarray) -> np.ndarray:
        """(…, k) coordinates of faces (…, n, 3) along the directions."""
        faces = np.asarray(faces, np.float64)
        flat = (faces - self.mean).reshape(-1, self.mean.size)
        return flat @ self.directions.reshape(self.directions.shape[0], -1).T

    def classify(self, faces: np.ndarray) -> list:
        """Nearest class mean in the discriminant space, for each face."""
        z = self.project(faces)
        d = ((z[:, None, :] - self.class_means[None]) ** 2).sum(-1)
        return [self.classes[i] for i in d.argmin(1)]


def fit_discriminant(faces: np.ndarray, labels: Sequence, classes: Sequence[str] | None = None,
                     pca: PCA | None = None) -> DiscriminantModel:
    """PCA + mLDA directions between the classes of the labels. ``pca``: ``asm.fit_pca(faces)``
    of these same faces, to reuse (e.g. with ``fit_tensor``) instead of computing it again."""
    faces = faces_array(faces)
    labels = labels_array(labels, faces.shape[0])
    classes = list(dict.fromkeys(labels)) if classes is None else list(classes)
    if len(classes) < 2:
        raise InputError("discriminant directions need at least 2 classes")
    unknown = sorted(set(labels) - set(classes))
    if unknown:
        raise InputError(f"labels {unknown} are not among the classes {classes}")
    counts = {c: int(np.sum(labels == c)) for c in classes}
    few = {c: k for c, k in counts.items() if k < 2}
    if few:
        raise InputError(f"classes need at least 2 faces each: {few}")
    if pca is not None:
        pca.require_fits(faces, "fit_discriminant")
    X = sample_matrix(faces)
    idx = np.array([classes.index(l) for l in labels], np.int32)
    r = _native.model.discriminant_directions(X, idx, len(classes), pca=None if pca is None else pca.native)
    n = faces.shape[1]
    return DiscriminantModel(tuple(classes), r.mean.reshape(n, 3), r.directions.reshape(-1, n, 3),
                             r.eigenvalues, r.class_means, r.class_sds, int(r.n_modes), int(r.n_raised))
