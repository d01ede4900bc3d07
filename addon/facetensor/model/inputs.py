"""Input checks shared by the models: faces in correspondence and their labels."""
from __future__ import annotations

import numpy as np

from ..errors import InputError


def faces_array(faces) -> np.ndarray:
    """``faces`` as an (N, n_vertices, 3) array, or a ValueError saying what it is instead."""
    faces = np.asarray(faces)
    if faces.ndim != 3 or faces.shape[2] != 3:
        raise InputError(f"faces must be an (N, n_vertices, 3) array, got shape {faces.shape}")
    return faces


def labels_array(labels, n_faces: int, what: str = "labels") -> np.ndarray:
    """One label per face, as strings."""
    labels = np.asarray(labels).astype(str)
    if labels.shape != (n_faces,):
        raise InputError(f"got {labels.size} {what} for {n_faces} faces")
    return labels


def sample_matrix(faces: np.ndarray) -> np.ndarray:
    """(N, 3n) rows of faces, float32 in place or float64, checked finite."""
    X = faces.reshape(faces.shape[0], -1)
    if X.dtype != np.float32:
        X = np.ascontiguousarray(X, np.float64)
    if not np.isfinite(X).all():
        bad = int(np.argwhere(~np.isfinite(X))[0, 0])
        raise InputError(f"face {bad} has NaN or infinite coordinates")
    return np.ascontiguousarray(X)
