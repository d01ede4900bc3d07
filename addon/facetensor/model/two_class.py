"""Two-class PCA + mLDA expression direction, and its model file.

The numerics run in the native core (``_native.model.two_class_direction``); this
module names the classes, checks the input, and keeps what a control in
Blender needs: the unit direction, each class's mean and spread along it, and
the vertex count of the template it was learnt on.

Control units: 0 is class 0's mean and 1 class 1's mean along the direction,
so ``base + t * delta`` walks a face from one class to the other; the ±3 sd
limits of the paper become ``control_range``.
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .. import _native
from ..errors import InputError
from . import model_file
from .inputs import faces_array, labels_array, sample_matrix
from .limits import LIMIT_SD

KIND = "two_class_direction"


@dataclass(frozen=True)
class TwoClassModel:
    """PCA + mLDA between two classes: the mean face, the unit direction and each class's spread along it."""
    kind: ClassVar[str] = KIND  # the model file's kind (model/__init__.py: load_model)
    classes: tuple[str, str]     # (from, to), e.g. ("neutral", "happiness")
    mean: np.ndarray             # (n, 3) float32, mean of all training faces
    direction: np.ndarray        # (n, 3) float32, unit length as one 3n vector
    class_means: tuple[float, float]  # training faces' coordinates along the direction
    class_sds: tuple[float, float]
    class_sizes: tuple[int, int]
    n_modes: int                 # PCA modes the discriminant lives in
    n_raised: int                # within-class eigenvalues raised by mLDA
    units: str = "cm"
    source: str = ""             # data set the model was learnt from

    @property
    def vertex_count(self) -> int:
        return int(self.mean.shape[0])

    @property
    def separation(self) -> float:
        """Distance between the class means along the direction (model units)."""
        return self.class_means[1] - self.class_means[0]

    @property
    def delta(self) -> np.ndarray:
        """(n, 3) float32 displacement of one control unit: class 0 mean to class 1 mean."""
        return (self.direction * np.float32(self.separation)).astype(np.float32)

    @property
    def control_range(self) -> tuple[float, float]:
        """The paper's limits, class 0 mean - 3 sd to class 1 mean + 3 sd, in control units."""
        return (-LIMIT_SD * self.class_sds[0] / self.separation,
                1.0 + LIMIT_SD * self.class_sds[1] / self.separation)

    def project(self, faces: np.ndarray) -> np.ndarray:
        """Control-unit coordinate of each face (…, n, 3): 0 at class 0's mean, 1 at class 1's."""
        faces = np.asarray(faces, np.float64).reshape(-1, self.vertex_count * 3)
        z = (faces - self.mean.reshape(1, -1)) @ self.direction.reshape(-1).astype(np.float64)
        return (z - self.class_means[0]) / self.separation

    def synthesise(self, base: np.ndarray, t) -> np.ndarray:
        """``base + t * delta`` for a scalar t, (n, 3), or for a sequence of t, (k, n, 3)."""
        base = np.asarray(base)
        if base.shape != self.mean.shape:
            raise InputError(f"base face has shape {base.shape}, the model needs {self.mean.shape}")
        ts = np.atleast_1d(np.asarray(t, np.float64))
        out = _native.synthesise.walk(base.reshape(-1).astype(np.float32), self.delta.reshape(-1), ts)
        out = out.reshape(ts.size, self.vertex_count, 3)
        return out[0] if np.ndim(t) == 0 else out

    def save(self, path: str | os.PathLike) -> None:
        model_file.save(path, KIND, {
            "classes": np.array(self.classes),
            "mean": self.mean, "direction": self.direction,
            "class_means": np.array(self.class_means), "class_sds": np.array(self.class_sds),
            "class_sizes": np.array(self.class_sizes), "n_modes": np.array(self.n_modes),
            "n_raised": np.array(self.n_raised), "units": np.array(self.units),
            "source": np.array(self.source),
        })

    @classmethod
    def load(cls, path: str | os.PathLike) -> TwoClassModel:
        f = model_file.load(path, KIND)
        n = f.array("mean", np.float32, ndim=2).shape[0]
        return cls(
            classes=tuple(str(c) for c in f.array("classes", str, shape=(2,))),
            mean=f.array("mean", np.float32, shape=(n, 3)),
            direction=f.array("direction", np.float32, shape=(n, 3)),
            class_means=tuple(float(v) for v in f.array("class_means", np.float64, shape=(2,))),
            class_sds=tuple(float(v) for v in f.array("class_sds", np.float64, shape=(2,))),
            class_sizes=tuple(int(v) for v in f.array("class_sizes", np.int64, shape=(2,))),
            n_modes=int(f.array("n_modes", np.int64, shape=())),
            n_raised=int(f.array("n_raised", np.int64, shape=())),
            units=str(f.array("units", str, shape=())),
            source=str(f.array("source", str, shape=())),
        ).checked(str(path))

    def checked(self, where: str = "model") -> TwoClassModel:
        if not self.separation > 0:
            raise InputError(f"{where}: the class means coincide along the direction; nothing to walk")
        return self


def fit_two_class(faces: np.ndarray, labels: Sequence, classes: tuple[str, str],
                  max_modes: int = -1, units: str = "cm", source: str = "") -> TwoClassModel:
    """Learn the most discriminant direction from class ``classes[0]`` to ``classes[1]``.

    faces: (N, n, 3) vertices in correspondence (float32 is used in place);
    labels: N class names, each one of ``classes``.
    """
    faces = faces_array(faces)
    labels = labels_array(labels, faces.shape[0])
    a, b = (str(c) for c in classes)
    if a == b:
        raise InputError(f"the two classes must differ, got {a!r} twice")
    unknown = sorted(set(labels) - {a, b})
    if unknown:
        raise InputError(f"labels {unknown} are neither {a!r} nor {b!r}")
    for name in (a, b):
        count = int(np.sum(labels == name))
        if count < 2:
            raise InputError(f"class {name!r} has {count} face(s); at least 2 per class are needed "
                             "to estimate its spread")
    X = sample_matrix(faces)
    r = _native.model.two_class_direction(X, (labels == b).astype(np.int32), max_modes)
    n = faces.shape[1]
    return TwoClassModel(
        classes=(a, b),
        mean=r.mean.reshape(n, 3).astype(np.float32),
        direction=r.direction.reshape(n, 3).astype(np.float32),
        class_means=tuple(r.class_means), class_sds=tuple(r.class_sds),
        class_sizes=tuple(int(v) for v in r.class_sizes),
        n_modes=int(r.n_modes), n_raised=int(r.n_raised), units=units, source=source,
    ).checked()
